//! The repaired triangulation equals a fresh Bowyer–Watson build of the same positions,
//! step after step, for random walks, shear flows and lattices with exact cocircular
//! ties; failures are detected and rebuilt.
//!
//! The long runs (2000 steps of each motion) take a few seconds in the optimised dev
//! profile and run with the rest.

use super::*;
use crate::geometry::delaunay::Triangulation;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

/// Triangles as sets: each rotated to start at its smallest vertex (orientation kept),
/// sorted.
fn canonical(tris: impl Iterator<Item = [usize; 3]>) -> Vec<[usize; 3]> {
    let mut v: Vec<[usize; 3]> = tris
        .map(|mut t| {
            let k = (0..3).min_by_key(|&k| t[k]).unwrap_or(0);
            t.rotate_left(k);
            t
        })
        .collect();
    v.sort_unstable();
    v
}

/// The repaired triangulation is the fresh build's, and a valid Delaunay triangulation.
fn assert_matches_fresh(kin: &KineticDelaunay, pts: &[[f64; 2]], step: usize) {
    let fresh = Triangulation::new(pts).unwrap();
    let mine = canonical(kin.triangles());
    assert_eq!(
        mine,
        canonical(fresh.triangles.iter().copied()),
        "step {step}: repaired triangulation differs from a fresh build"
    );
    let t = kin.to_triangulation();
    if step.is_multiple_of(16) {
        t.sanity_check()
            .unwrap_or_else(|e| panic!("step {step}: {e}"));
    }
    assert_eq!(t.hull, fresh.hull, "step {step}: hull");
    assert_eq!(t.edges(), fresh.edges(), "step {step}: edges");
}

/// Counts over a run.
#[derive(Debug, Default)]
struct Tally {
    steps: usize,
    flips: usize,
    rebuilds: usize,
    inverted: usize,
    reinserted: usize,
}

impl Tally {
    fn add(&mut self, r: &UpdateReport) {
        self.steps += 1;
        self.flips += r.flips;
        self.reinserted += r.reinserted;
        if let Some(reason) = r.rebuilt {
            self.rebuilds += 1;
            if matches!(reason, RebuildReason::Inverted { .. }) {
                self.inverted += 1;
            }
        }
    }
}

fn random_points(n: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = SmallRng::seed_from_u64(seed);
    (0..n).map(|_| [rng.random(), rng.random()]).collect()
}

/// Random walk of `n` points in the unit square, each step a uniform displacement of up
/// to `frac` of the mean spacing per axis, reflected at the walls.
fn random_walk(n: usize, steps: usize, frac: f64, seed: u64) -> Tally {
    let mut pts = random_points(n, seed);
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    let mut rng = SmallRng::seed_from_u64(seed ^ 0xabc);
    #[allow(clippy::cast_precision_loss)]
    let s = frac / (n as f64).sqrt();
    let mut tally = Tally::default();
    for step in 0..steps {
        for p in &mut pts {
            for c in p.iter_mut() {
                let mut x = *c + s * (2.0 * rng.random::<f64>() - 1.0);
                if x < 0.0 {
                    x = -x;
                }
                if x > 1.0 {
                    x = 2.0 - x;
                }
                *c = x;
            }
        }
        let r = kin.update(&pts).unwrap();
        tally.add(&r);
        assert_matches_fresh(&kin, &pts, step);
    }
    tally
}

/// A blob of `n` random points sheared by `v_x = γ (y − ½)` (plus a slow rotation, so
/// the hull keeps changing), `steps` steps of `dt`.
fn shear(n: usize, steps: usize, seed: u64) -> Tally {
    let mut pts = random_points(n, seed);
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    let mut tally = Tally::default();
    #[allow(clippy::cast_precision_loss)]
    let dt = 0.01 / (n as f64).sqrt(); // 1 % of the spacing per step at unit rate
    for step in 0..steps {
        for p in &mut pts {
            let (x, y) = (p[0] - 0.5, p[1] - 0.5);
            // shear rate 1 plus a rotation at rate 0.3
            p[0] += dt * (y - 0.3 * y);
            p[1] += dt * (0.3 * x);
        }
        let r = kin.update(&pts).unwrap();
        tally.add(&r);
        assert_matches_fresh(&kin, &pts, step);
    }
    tally
}

/// A 16 × 16 square lattice on a grid of 1/8 of its spacing: each step a random third of
/// the points moves by one grid unit (or back to its lattice site), so exactly cocircular
/// quadruples (every unperturbed square, and many others) appear and disappear, and
/// collinear hull points come and go.
fn lattice_ties(steps: usize, seed: u64) -> Tally {
    let m = 16;
    let unit = 1.0 / 8.0;
    let site: Vec<[i64; 2]> = (0..m * m).map(|k| [8 * (k % m), 8 * (k / m)]).collect();
    let mut grid = site.clone();
    #[allow(clippy::cast_precision_loss)]
    let pos = |g: &[[i64; 2]]| -> Vec<[f64; 2]> {
        g.iter()
            .map(|q| [q[0] as f64 * unit + 3.0, q[1] as f64 * unit - 2.0])
            .collect()
    };
    let mut pts = pos(&grid);
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    let mut rng = SmallRng::seed_from_u64(seed);
    let mut tally = Tally::default();
    for step in 0..steps {
        for (k, q) in grid.iter_mut().enumerate() {
            match rng.random_range(0..6) {
                0 => q[0] += 1,
                1 => q[0] -= 1,
                2 => q[1] += rng.random_range(-1..=1),
                3 => *q = site[k],
                _ => {}
            }
            // stay within 2 grid units of the site: no two points ever coincide
            q[0] = q[0].clamp(site[k][0] - 2, site[k][0] + 2);
            q[1] = q[1].clamp(site[k][1] - 2, site[k][1] + 2);
        }
        pts = pos(&grid);
        let r = kin.update(&pts).unwrap();
        tally.add(&r);
        assert_matches_fresh(&kin, &pts, step);
    }
    tally
}

#[test]
fn random_walk_repairs_to_the_fresh_build() {
    let t = random_walk(300, 120, 0.01, 1);
    eprintln!("{t:?}");
    assert!(t.flips > 0, "{t:?}");
    assert!(t.rebuilds < t.steps / 4, "{t:?}");
}

#[test]
fn larger_steps_flip_more_and_stay_exact() {
    // 20 % of the spacing per step: many inverted triangles, their vertices deleted and
    // re-inserted (or, past the limit, a fresh build)
    let t = random_walk(300, 60, 0.2, 2);
    eprintln!("{t:?}");
    assert!(t.reinserted > 0 && t.flips > 60, "{t:?}");
    // a motion that inverts everything (a mirror image) is rebuilt
    let pts = random_points(300, 7);
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    let mirrored: Vec<[f64; 2]> = pts.iter().map(|p| [-p[0], p[1]]).collect();
    let r = kin.update(&mirrored).unwrap();
    assert!(
        matches!(r.rebuilt, Some(RebuildReason::Inverted { .. })),
        "{r:?}"
    );
    assert_matches_fresh(&kin, &mirrored, 0);
}

#[test]
fn shear_flow_repairs_to_the_fresh_build() {
    let t = shear(300, 150, 3);
    eprintln!("{t:?}");
    assert!(t.flips > 0, "{t:?}");
}

#[test]
fn lattice_with_cocircular_ties_repairs_to_the_fresh_build() {
    let t = lattice_ties(60, 4);
    eprintln!("{t:?}");
    assert!(t.flips > 0, "{t:?}");
}

#[test]
fn long_runs_repair_to_the_fresh_build() {
    let t = random_walk(300, 2000, 0.01, 11);
    eprintln!("random walk: {t:?}");
    let t = shear(300, 2000, 12);
    eprintln!("shear: {t:?}");
    let t = lattice_ties(1000, 13);
    eprintln!("lattice ties: {t:?}");
}

#[test]
fn unmoved_points_check_nothing() {
    let pts = random_points(200, 5);
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    let r = kin.update(&pts).unwrap();
    assert_eq!(r, UpdateReport::default());
    // one point moved: only the edges of the quads around it are tested
    let mut moved = pts.clone();
    moved[17][0] += 1e-4;
    let r = kin.update(&moved).unwrap();
    assert!(r.checked > 0 && r.checked < 60, "{r:?}");
    assert_matches_fresh(&kin, &moved, 0);
}

#[test]
fn inversion_is_repaired_by_reinsertion() {
    // a point of a square's fan jumps across the opposite edge
    let mut pts = vec![
        [0.0, 0.0],
        [1.0, 0.0],
        [1.0, 1.0],
        [0.0, 1.0],
        [0.5, 0.45],
        [2.0, 0.5],
    ];
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    pts[4] = [1.5, 0.5];
    let r = kin.update(&pts).unwrap();
    assert!(r.rebuilt.is_none() && r.reinserted >= 1, "{r:?}");
    assert_matches_fresh(&kin, &pts, 0);
    assert_eq!(kin.rebuilds(), 0);
}

#[test]
fn hull_vertex_moving_inwards_is_flipped_off_the_hull() {
    // the top vertex of a pentagon moves below the chord of its neighbours: the hull
    // turns right there and a ghost flip removes it
    let mut pts = vec![
        [0.0, 0.0],
        [2.0, 0.0],
        [2.0, 1.0],
        [1.0, 1.2],
        [0.0, 1.0],
        [1.0, 0.5],
    ];
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    assert_eq!(kin.to_triangulation().hull.len(), 5);
    pts[3] = [1.0, 0.9];
    let r = kin.update(&pts).unwrap();
    assert!(r.rebuilt.is_none(), "{r:?}");
    assert!(r.flips >= 1);
    assert_eq!(kin.to_triangulation().hull.len(), 4);
    assert_matches_fresh(&kin, &pts, 0);
    // and back out again: now point 3 is outside the hull, so the triangle below the
    // hull edge 2-4 is inverted: 3 is deleted and re-inserted outside the hull
    pts[3] = [1.0, 1.2];
    let r = kin.update(&pts).unwrap();
    assert!(r.rebuilt.is_none() && r.reinserted >= 1, "{r:?}");
    assert_matches_fresh(&kin, &pts, 1);
}

#[test]
fn collinear_hull_points_stay_vertices() {
    // the bottom row of a lattice is collinear; moving the middle one along the line
    // keeps it a hull vertex, moving it above the line takes it off the hull
    let mut pts: Vec<[f64; 2]> = (0..12)
        .map(|k| [f64::from(k % 4), f64::from(k / 4)])
        .collect();
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    pts[1][0] += 0.25;
    kin.update(&pts).unwrap();
    assert_matches_fresh(&kin, &pts, 0);
    assert!(kin.to_triangulation().hull.contains(&1));
    pts[1][1] += 0.01;
    let r = kin.update(&pts).unwrap();
    assert!(r.rebuilt.is_none(), "{r:?}");
    assert_matches_fresh(&kin, &pts, 1);
    assert!(!kin.to_triangulation().hull.contains(&1));
}

#[test]
fn bad_input_is_rejected_and_recovered_from() {
    let pts = random_points(50, 6);
    let mut kin = KineticDelaunay::new(&pts).unwrap();
    assert!(kin.update(&pts[..49]).is_err());
    let mut bad = pts.clone();
    bad[3] = [f64::NAN, 0.0];
    assert_eq!(kin.update(&bad).unwrap_err(), Error::NonFinite { index: 3 });
    // two points made to coincide: the triangle between them is degenerate, the fresh
    // build names them
    let mut dup = pts.clone();
    dup[9] = dup[4];
    assert_eq!(
        kin.update(&dup).unwrap_err(),
        Error::Duplicate {
            first: 4,
            second: 9
        }
    );
    let r = kin.update(&pts).unwrap();
    assert_eq!(r.rebuilt, Some(RebuildReason::AfterError));
    assert_matches_fresh(&kin, &pts, 0);
    let line: Vec<[f64; 2]> = (0..5).map(|i| [f64::from(i), 2.0 * f64::from(i)]).collect();
    assert_eq!(
        KineticDelaunay::new(&line).unwrap_err(),
        Error::Collinear { n: 5 }
    );
}

#[test]
fn ring_walks_the_star_counter_clockwise() {
    let pts = vec![[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.4, 0.6]];
    let kin = KineticDelaunay::new(&pts).unwrap();
    let mut vs = Vec::new();
    kin.vertex_slots(&mut vs);
    let (mut ring, mut slots) = (Vec::new(), Vec::new());
    kin.ring(4, vs[4], &mut ring, &mut slots).unwrap();
    assert_eq!(ring.len(), 4);
    // consecutive neighbours turn counter-clockwise around the centre
    for i in 0..4 {
        let (a, b) = (pts[ring[i] as usize], pts[ring[(i + 1) % 4] as usize]);
        assert!(orient2d(pts[4], a, b) > 0.0);
    }
    // a hull vertex: its ring contains the ghost once
    ring.clear();
    slots.clear();
    kin.ring(0, vs[0], &mut ring, &mut slots).unwrap();
    assert_eq!(ring.iter().filter(|&&v| v == GHOST).count(), 1);
    let other = kin.slots().iter().position(|t| !t.v.contains(&0)).unwrap();
    assert!(kin.ring(0, other as u32, &mut ring, &mut slots).is_err());
}
