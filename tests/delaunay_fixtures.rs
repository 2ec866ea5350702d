//! Robustness suite: the delaunator point sets (inputs that broke other
//! triangulators; several hold duplicates, merged here), `robust1.json` rescaled,
//! and large regular / perturbed grids (1000 × 1000) with the diagonal check.
//! The `issueN` / `issueNjs` names are delaunator's own file names (inputs from its
//! bug reports), kept so that `tests/fixtures/delaunator/` matches the upstream files.

use _core::geometry::delaunay::hilbert::hilbert_order;
use _core::geometry::delaunay::{DuplicatePolicy, Triangulation};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};
use std::collections::HashSet;
use std::path::PathBuf;

const FIXTURES: [&str; 16] = [
    "basic",
    "grid",
    "issue10",
    "issue11js",
    "issue13js",
    "issue24",
    "issue24js",
    "issue43js",
    "issue44js",
    "robust1",
    "robust2",
    "robust3",
    "robust4",
    "robust5",
    "robust6",
    "ukraine",
];

fn load(name: &str) -> Vec<[f64; 2]> {
    let path: PathBuf = [
        env!("CARGO_MANIFEST_DIR"),
        "tests",
        "fixtures",
        "delaunator",
    ]
    .iter()
    .collect::<PathBuf>()
    .join(format!("{name}.json"));
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
    let v: Vec<[f64; 2]> = serde_json::from_str(&text).unwrap();
    assert!(!v.is_empty());
    v
}

fn merged_ok(pts: &[[f64; 2]], what: &str) -> Triangulation {
    let t = Triangulation::with_duplicates(pts, DuplicatePolicy::Merge)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    t.sanity_check().unwrap_or_else(|e| panic!("{what}: {e}"));
    t
}

#[test]
fn every_delaunator_fixture_passes() {
    for name in FIXTURES {
        let pts = load(name);
        let t = merged_ok(&pts, name);
        let distinct: HashSet<[u64; 2]> = pts
            .iter()
            .map(|p| [(p[0] + 0.0).to_bits(), (p[1] + 0.0).to_bits()])
            .collect();
        let reps = (0..pts.len()).filter(|&i| t.merged[i] == i).count();
        assert_eq!(reps, distinct.len(), "{name}: merge count");
        // Reject names a real duplicate pair, or succeeds when there is none
        match Triangulation::new(&pts) {
            Ok(_) => assert_eq!(distinct.len(), pts.len(), "{name}"),
            Err(_e @ _core::Error::Duplicate { first, second }) => {
                assert!(first < second && pts[first] == pts[second], "{name}");
            }
            Err(e) => panic!("{name}: {e}"),
        }
    }
}

#[test]
fn robust1_rescaled() {
    let pts = load("robust1");
    for scale in [1e-9, 1e-2, 1e2, 1e9] {
        let s: Vec<[f64; 2]> = pts.iter().map(|p| [p[0] * scale, p[1] * scale]).collect();
        merged_ok(&s, &format!("robust1 x {scale}"));
    }
}

/// Grid of `n × n` points `(i, j) · h + origin`, index `i·n + j`.
fn grid(n: usize, h: f64, origin: [f64; 2]) -> Vec<[f64; 2]> {
    (0..n * n)
        .map(|k| {
            [
                origin[0] + (k / n) as f64 * h,
                origin[1] + (k % n) as f64 * h,
            ]
        })
        .collect()
}

#[test]
fn grid_1000x1000_same_diagonal() {
    let n = 1000;
    let pts = grid(n, 1.0, [-500.0, 250.0]);
    let t = merged_ok(&pts, "1000x1000 grid");
    assert_eq!(t.num_triangles(), 2 * (n - 1) * (n - 1));
    // every cell has exactly one diagonal, always the same one: (i+1, j)-(i, j+1)
    let edges = t.edges();
    assert_eq!(edges.len(), 2 * n * (n - 1) + (n - 1) * (n - 1));
    for &[a, b] in &edges {
        let (ia, ja, ib, jb) = (a / n, a % n, b / n, b % n);
        let axis = (ia == ib && jb == ja + 1) || (ib == ia + 1 && ja == jb);
        let anti = ib == ia + 1 && jb + 1 == ja;
        assert!(
            axis || anti,
            "edge {a}-{b} is neither a grid edge nor the anti-diagonal"
        );
    }
}

#[test]
fn perturbed_grid_1000x1000() {
    let n = 1000;
    let mut rng = SmallRng::seed_from_u64(0x5eed);
    let h = 1.0 / (n as f64 + 1.0);
    let pts: Vec<[f64; 2]> = grid(n, h, [h, h])
        .into_iter()
        .map(|p| {
            [
                p[0] + 0.1 * h * (rng.random::<f64>() - 0.5),
                p[1] + 0.1 * h * (rng.random::<f64>() - 0.5),
            ]
        })
        .collect();
    merged_ok(&pts, "perturbed 1000x1000 grid");
}

/// Points rounded onto a circle (nearly cocircular everywhere) and a long
/// collinear run plus one apex: degenerate, and valid with the exact triangle count
/// (their build time is in the criterion bench `benches/delaunay.rs`, group
/// `degenerate`, not asserted here: timings are not tests).
#[test]
fn circle_and_collinear_plus_one_large() {
    let n = 100_000;
    let circle: Vec<[f64; 2]> = (0..n)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / n as f64;
            [a.cos(), a.sin()]
        })
        .collect();
    let t = merged_ok(&circle, "circle");
    assert_eq!(t.num_triangles() + 2 + t.hull.len(), 2 * n);
    let mut line: Vec<[f64; 2]> = (0..n).map(|i| [i as f64, 0.5 * i as f64]).collect();
    line.push([3.0, 1e5]);
    let t = merged_ok(&line, "collinear plus one");
    assert_eq!(t.num_triangles(), n - 1);
}

/// A dense cluster far below the Hilbert grid resolution of the bounding box:
/// 10^5 points in a 1e-9 square plus two far corners. The insertion order must
/// still be spatially coherent (the cell is refined recursively): the tour through the
/// cluster in insertion order is as short as a space-filling curve's, `O(√n · s)` for
/// `n` points in a square of side `s` (about `0.7 √n s`), where an order that ignored
/// the cluster's structure (index order, i.e. random here) would be `≈ 0.52 n s`.
#[test]
fn tiny_cluster_in_a_large_box() {
    let mut rng = SmallRng::seed_from_u64(7);
    let mut pts: Vec<[f64; 2]> = (0..100_000)
        .map(|_| {
            [
                0.5 + 1e-9 * rng.random::<f64>(),
                0.5 + 1e-9 * rng.random::<f64>(),
            ]
        })
        .collect();
    pts.push([0.0, 0.0]);
    pts.push([1.0, 1.0]);
    pts.push([0.0, 1.0]);
    merged_ok(&pts, "tiny cluster");
    let order = hilbert_order(&pts);
    let cluster: Vec<[f64; 2]> = order
        .iter()
        .map(|&i| pts[i as usize])
        .filter(|p| p[0] > 0.25 && p[0] < 0.75)
        .collect();
    let tour: f64 = cluster
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    let n = cluster.len() as f64;
    let side = 1e-9;
    assert!(
        tour < 2.0 * n.sqrt() * side,
        "insertion tour {tour:e} is not spatially coherent (random order: {:e})",
        0.52 * n * side
    );
}
