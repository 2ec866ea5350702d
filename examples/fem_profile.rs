//! The stages of `pdf.laplacian(points, method="fem-lumped")` run from Rust on uniform
//! random points, each timed, repeated: the particle set, the FEM mesh (Delaunay along
//! the curve), the near-duplicate check, the default boundary rows, the lumped
//! Laplacian (assembly and relabelling). For `perf record` (or callgrind) on the FEM
//! path without the Python layer:
//!
//! ```text
//! cargo build --release --example fem_profile
//! RAYON_NUM_THREADS=1 target/release/examples/fem_profile 1000000 4
//! ```

use _core::operators::fem::Mesh;
use _core::particles::ParticleSet;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::hint::black_box;
use std::time::Instant;

fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(1_000_000);
    let reps: usize = std::env::args()
        .nth(2)
        .and_then(|s| s.parse().ok())
        .unwrap_or(3);
    let mut rng = SmallRng::seed_from_u64(7);
    let pts: Vec<[f64; 2]> = (0..n).map(|_| [rng.random(), rng.random()]).collect();
    for _ in 0..reps {
        let t0 = Instant::now();
        let s = ParticleSet::new(pts.clone(), None).unwrap();
        let t1 = Instant::now();
        let m = Mesh::from_particles(&s).unwrap();
        let t2 = Instant::now();
        black_box(s.near_duplicate(1e-8).unwrap());
        let t3 = Instant::now();
        let layer = s.boundary_layer().unwrap();
        let mut mask = vec![false; n];
        for &a in layer.iter() {
            mask[a] = true;
        }
        let t4 = Instant::now();
        let l = m.laplacian_lumped(Some(&mask)).unwrap();
        let t5 = Instant::now();
        println!(
            "set {:.3} mesh {:.3} dup {:.3} layer {:.3} lumped {:.3} total {:.3}",
            (t1 - t0).as_secs_f64(),
            (t2 - t1).as_secs_f64(),
            (t3 - t2).as_secs_f64(),
            (t4 - t3).as_secs_f64(),
            (t5 - t4).as_secs_f64(),
            (t5 - t0).as_secs_f64()
        );
        black_box(l);
    }
}
