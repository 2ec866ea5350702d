//! A single run of the Delaunay triangulation and (optionally) its box-closed Voronoi
//! dual on uniform random points, for instruction counts under callgrind (whose counts,
//! unlike wall-clock times, do not depend on the load of a shared machine):
//!
//! ```text
//! cargo build --release --example dual_profile
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/dual_profile 100000 tri
//! RAYON_NUM_THREADS=1 valgrind --tool=callgrind target/release/examples/dual_profile 100000 dual
//! ```
//!
//! The dual's count is the difference of the two runs (`dual` triangulates too).

use std::hint::black_box;

use _core::geometry::delaunay::Triangulation;
use _core::geometry::voronoi::{Dual, Rect};
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

fn main() {
    let mut args = std::env::args().skip(1);
    let n: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(100_000);
    let mode = args.next().unwrap_or_else(|| "dual".into());
    let mut rng = SmallRng::seed_from_u64(7);
    let pts: Vec<[f64; 2]> = (0..n).map(|_| [rng.random(), rng.random()]).collect();
    let tri = Triangulation::new(&pts).expect("random points triangulate");
    if mode == "dual" {
        let dual = Dual::from_triangulation(&tri, Rect::new(0.0, 0.0, 1.0, 1.0))
            .expect("points are in the box");
        let total: f64 = dual.areas.iter().sum();
        println!("{n} points, {} edges, area {total}", dual.num_edges());
        black_box(dual);
    } else {
        println!("{n} points, {} triangles", tri.num_triangles());
    }
    black_box(tri);
}
