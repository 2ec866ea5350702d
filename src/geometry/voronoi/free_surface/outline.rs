//! The boundary of a closed cell as a polygon, for drawing: the pieces that
//! [`super::closed_cell`] integrates, in the order it integrates them, with each disk arc
//! replaced by chords.
//!
//! # Chords
//!
//! An arc of angle `ψ` on the circle of radius `R` is split into `n = ⌈ψ/θ⌉` equal chords
//! (`θ` the largest angle per chord, [`Outline::new`]); consecutive arcs of the cell (the
//! sectors of a wall cell between two edges outside the disk) are merged first, so a
//! surface arc is split evenly whatever the polygon edges it spans. The polygon then lacks
//! the circular segments between the chords and the arc:
//!
//! ```text
//!   V_a − |P_a| = ½ R² Σ_arcs (ψ − n sin(ψ/n)) ≤ (R² θ² / 12) Σ_arcs ψ ≤ π R² θ² / 6,
//! ```
//!
//! since `x − sin x ≤ x³/6`; each chord's sagitta is `R(1 − cos(ψ/2n)) ≤ Rθ²/8`. At the
//! default `θ = 10°` that is at most `0.016 R²` per cell (a lone particle's full disk loses
//! 0.51 % of `πR²`), and the boundary is within `0.0038 R` of the arc. A cell with no arc
//! is the exact polygon: its area is the one [`super::closed_cell`] sums, to round-off
//! and the merge of near-coincident vertices below.
//!
//! The vertices are relative to the particle, counter-clockwise; the cell is convex (a
//! Voronoi cell ∩ a disk ∩ a box) and so is the polygon (its vertices lie on the cell's
//! boundary in order). Consecutive vertices closer than `1e-12` of the cell's size (the
//! circumcentre that ends one face and starts the next, computed from each) are merged,
//! which changes the area by less than `1e-12` of the cell's size squared; without the
//! merge, the round-off between the two copies can point the tiny edge between them
//! backwards, and the polygon would not be simple.

/// One piece of a cell's boundary, relative to the particle.
#[derive(Debug, Clone, Copy)]
enum Piece {
    /// A straight piece (a face or a wall) from `.0` to `.1`.
    Straight([f64; 2], [f64; 2]),
    /// A counter-clockwise arc of the disk from the point `start` (on the circle) through
    /// the angle `psi`.
    Arc { start: [f64; 2], psi: f64 },
}

/// The polygon of one closed cell (see the module docs); reused from cell to cell.
#[derive(Debug, Clone)]
pub(crate) struct Outline {
    max_angle: f64,
    /// Disk radius `R_a` of the current cell.
    radius: f64,
    pieces: Vec<Piece>,
    /// The polygon, relative to the particle.
    pub(crate) vertices: Vec<[f64; 2]>,
}

impl Outline {
    /// An outline whose arcs get chords of at most `max_angle` radians (finite, > 0).
    pub(crate) fn new(max_angle: f64) -> Self {
        debug_assert!(max_angle.is_finite() && max_angle > 0.0);
        Self {
            max_angle,
            radius: 0.0,
            pieces: Vec::new(),
            vertices: Vec::new(),
        }
    }

    /// Start a cell whose disk has radius² `ra2` (`+∞`: no disk, so no arc).
    pub(crate) fn begin(&mut self, ra2: f64) {
        self.radius = ra2.sqrt();
        self.pieces.clear();
        self.vertices.clear();
    }

    /// A straight piece from `x` to `y`.
    pub(crate) fn straight(&mut self, x: [f64; 2], y: [f64; 2]) {
        self.pieces.push(Piece::Straight(x, y));
    }

    /// An arc from the direction of `start` through the angle `psi` (the point is put on
    /// the circle).
    pub(crate) fn arc(&mut self, start: [f64; 2], psi: f64) {
        let s = start[0].hypot(start[1]);
        let start = if s > 0.0 {
            [self.radius * start[0] / s, self.radius * start[1] / s]
        } else {
            [self.radius, 0.0]
        };
        self.pieces.push(Piece::Arc { start, psi });
    }

    /// The vertices of a polygon given directly (a wall cell without disk).
    pub(crate) fn polygon(&mut self, v: &[[f64; 2]]) {
        self.vertices.extend_from_slice(v);
        self.dedup();
    }

    /// Turn the pieces into vertices.
    pub(crate) fn finish(&mut self) {
        let pieces = &mut self.pieces;
        if pieces.is_empty() {
            return;
        }
        // start at a straight piece, then merge runs of arcs (cyclically)
        if let Some(i0) = pieces.iter().position(|p| matches!(p, Piece::Straight(..))) {
            pieces.rotate_left(i0);
        }
        let mut merged: Vec<Piece> = Vec::with_capacity(pieces.len());
        for &p in pieces.iter() {
            match (merged.last_mut(), p) {
                (Some(Piece::Arc { psi, .. }), Piece::Arc { psi: more, .. }) => *psi += more,
                _ => merged.push(p),
            }
        }
        for p in merged {
            match p {
                Piece::Straight(x, y) => {
                    self.vertices.push(x);
                    self.vertices.push(y);
                }
                Piece::Arc { start, psi } => {
                    // the ends belong to the neighbouring straight pieces; alone, the arc
                    // is the whole circle and its start is a vertex
                    let alone = self.vertices.is_empty();
                    if alone {
                        self.vertices.push(start);
                    }
                    let n = chords(psi, self.max_angle);
                    #[allow(clippy::cast_precision_loss)]
                    let step = psi / n as f64;
                    for j in 1..n {
                        #[allow(clippy::cast_precision_loss)]
                        let (s, c) = (j as f64 * step).sin_cos();
                        self.vertices
                            .push([c * start[0] - s * start[1], s * start[0] + c * start[1]]);
                    }
                }
            }
        }
        self.dedup();
    }

    /// Merge consecutive vertices (cyclically) closer than [`MERGE`] times the largest
    /// distance of a vertex from the particle: the same point computed twice.
    fn dedup(&mut self) {
        let v = &mut self.vertices;
        let scale = v.iter().map(|p| p[0].hypot(p[1])).fold(0.0, f64::max);
        let tol2 = (MERGE * scale) * (MERGE * scale);
        let near = |p: [f64; 2], q: [f64; 2]| {
            let (dx, dy) = (p[0] - q[0], p[1] - q[1]);
            dx * dx + dy * dy <= tol2
        };
        let mut kept = 0;
        for i in 0..v.len() {
            if kept == 0 || !near(v[i], v[kept - 1]) {
                v[kept] = v[i];
                kept += 1;
            }
        }
        v.truncate(kept);
        while v.len() > 1 && near(v[0], v[v.len() - 1]) {
            v.pop();
        }
    }
}

/// Vertices closer than this fraction of the cell's size are merged.
///
/// The corner where two faces meet is computed once from each face (their common
/// circumcentre, from two triangles), and a face of a cocircular quadrilateral has two
/// ends that coincide: such pairs differ by round-off (measured: `1e-14` of the cell's
/// size or less on lattices and random clouds, where the next shortest edges were
/// `1e-4` of it). A genuine face shorter than `MERGE` times the cell's size is merged
/// too; either way the area changes by less than `MERGE · size²`.
const MERGE: f64 = 1e-12;

/// Number of chords for an arc of angle `psi` (at least one).
fn chords(psi: f64, max_angle: f64) -> usize {
    let n = (psi / max_angle).ceil();
    if n >= 1.0 {
        // an arc is at most 2π, so n is small
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let n = n as usize;
        n
    } else {
        1
    }
}
