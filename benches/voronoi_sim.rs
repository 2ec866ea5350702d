//! The per-step geometry of a Voronoi simulation (criterion): a fresh Delaunay build, the
//! flip repair after a typical step, and the full step geometry
//! (`VoronoiGeometry::update`: repair + closed cells + derivatives + FEM weights), plus the
//! matrix-free pressure force, at 10⁴ and 10⁵ particles.
//!
//! Input: a dam-break-like block — a perturbed square lattice (jitter ±10 % of the spacing)
//! in a tank with a free top — and a second copy of it moved by a uniform random step of up
//! to 1 % of the spacing per axis; every repaired iteration moves from one copy to the
//! other, so each is a genuine repair of a 1 % step.
//!
//! Instruction counts (independent of machine load) come from the same code run once under
//! callgrind: `VSIM_COUNT=<n> valgrind --tool=callgrind --toggle-collect='*count_<what>*'
//! target/release/deps/voronoi_sim-<hash>` with `<what>` one of `fresh`, `repair`, `step`,
//! `force` (each runs 4 times on single thread; divide by 4). Flips per step are printed.

use std::hint::black_box;

use _core::geometry::delaunay::kinetic::KineticDelaunay;
use _core::geometry::moving::{Boundary, VoronoiGeometry};
use _core::geometry::voronoi::Rect;
use criterion::{criterion_group, BenchmarkId, Criterion, Throughput};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// A block of about `n` particles (twice as tall as wide) of spacing 1 in a tank, and the
/// same block after a random step of up to 1 % of the spacing.
fn block(n: usize) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, Rect) {
    #[allow(
        clippy::cast_possible_truncation,
        clippy::cast_sign_loss,
        clippy::cast_precision_loss
    )]
    let w = ((n as f64 / 2.0).sqrt().round() as usize).max(2);
    let mut rng = SmallRng::seed_from_u64(0x5eed);
    let mut x = Vec::with_capacity(2 * w * w);
    for j in 0..2 * w {
        for i in 0..w {
            #[allow(clippy::cast_precision_loss)]
            x.push([
                0.5 + i as f64 + 0.2 * (rng.random::<f64>() - 0.5),
                0.5 + j as f64 + 0.2 * (rng.random::<f64>() - 0.5),
            ]);
        }
    }
    let y = x
        .iter()
        .map(|p| {
            [
                p[0] + 0.02 * (rng.random::<f64>() - 0.5),
                p[1] + 0.02 * (rng.random::<f64>() - 0.5),
            ]
        })
        .collect();
    #[allow(clippy::cast_precision_loss)]
    let tank = Rect::new(0.0, 0.0, 4.0 * w as f64, 4.0 * w as f64);
    (x, y, tank)
}

#[inline(never)]
fn count_fresh(x: &[[f64; 2]]) -> KineticDelaunay {
    KineticDelaunay::new(x).unwrap()
}

#[inline(never)]
fn count_repair(k: &mut KineticDelaunay, x: &[[f64; 2]]) -> usize {
    k.update(x).unwrap().flips
}

#[inline(never)]
fn count_step(g: &mut VoronoiGeometry, x: &[[f64; 2]]) -> usize {
    g.update(x).unwrap().triangulation.flips
}

#[inline(never)]
fn count_force(g: &VoronoiGeometry, p: &[f64], f: &mut [[f64; 2]]) {
    g.pressure_force(p, f).unwrap();
}

/// The fixed loop for callgrind (see the module docs).
fn count(n: usize) {
    let (x, y, tank) = block(n);
    let mut k = count_fresh(&x);
    let mut g = VoronoiGeometry::new(vec![1.0; x.len()], 1.0, Boundary::Walls(tank)).unwrap();
    g.update(&x).unwrap();
    let p = vec![1.0; x.len()];
    let mut f = vec![[0.0; 2]; x.len()];
    let mut flips = 0;
    for r in 0..4 {
        black_box(count_fresh(if r % 2 == 0 { &y } else { &x }));
        flips += count_repair(&mut k, if r % 2 == 0 { &y } else { &x });
        count_step(&mut g, if r % 2 == 0 { &y } else { &x });
        count_force(&g, &p, &mut f);
    }
    eprintln!(
        "{} particles: {} flips per repair, {} rebuilds",
        x.len(),
        flips / 4,
        k.rebuilds()
    );
}

fn bench(c: &mut Criterion) {
    let mut gr = c.benchmark_group("voronoi_sim");
    gr.sample_size(10);
    for n in [10_000usize, 100_000] {
        let (x, y, tank) = block(n);
        let m = x.len();
        gr.throughput(Throughput::Elements(m as u64));
        gr.bench_with_input(BenchmarkId::new("fresh_build", n), &n, |b, _| {
            b.iter(|| KineticDelaunay::new(black_box(&x)).unwrap());
        });
        let mut k = KineticDelaunay::new(&x).unwrap();
        let mut flip = false;
        let mut flips = (0usize, 0usize);
        gr.bench_with_input(BenchmarkId::new("flip_repair", n), &n, |b, _| {
            b.iter(|| {
                flip = !flip;
                let r = k.update(black_box(if flip { &y } else { &x })).unwrap();
                flips.0 += r.flips;
                flips.1 += 1;
            });
        });
        eprintln!(
            "flip_repair/{n}: {:.1} flips per step, {} rebuilds",
            flips.0 as f64 / flips.1.max(1) as f64,
            k.rebuilds()
        );
        let mut g = VoronoiGeometry::new(vec![1.0; m], 1.0, Boundary::Walls(tank)).unwrap();
        g.update(&x).unwrap();
        gr.bench_with_input(BenchmarkId::new("step_geometry", n), &n, |b, _| {
            b.iter(|| {
                flip = !flip;
                g.update(black_box(if flip { &y } else { &x })).unwrap();
            });
        });
        let p = vec![1.0; m];
        let mut f = vec![[0.0; 2]; m];
        gr.bench_with_input(BenchmarkId::new("pressure_force", n), &n, |b, _| {
            b.iter(|| g.pressure_force(black_box(&p), &mut f).unwrap());
        });
    }
    gr.finish();
}

criterion_group!(benches, bench);

fn main() {
    if let Some(n) = std::env::var("VSIM_COUNT")
        .ok()
        .and_then(|s| s.parse().ok())
    {
        count(n);
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
