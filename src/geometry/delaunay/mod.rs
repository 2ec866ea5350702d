//! 2D Delaunay triangulation by Bowyer–Watson (docs/definitions.md §2).
//!
//! A triangulation of points `P` is *Delaunay* if the circumcircle of every
//! triangle has no point of `P` strictly inside. Bowyer (1981) and Watson (1981)
//! build it incrementally: to insert `p`, remove every triangle whose circumcircle
//! contains `p` (the *cavity*, a star-shaped polygon around `p`) and connect `p` to
//! the cavity boundary. Equivalently, lifting `p ↦ (x, y, x² + y²)` onto the
//! paraboloid, the Delaunay triangulation is the projection of the lower convex hull
//! of the lifted points, and the cavity is the set of hull facets visible from the
//! lifted `p`.
//!
//! * [`predicates`]: exact `orient2d` / `incircle` (Shewchuk, crate `robust`) and the
//!   translation-invariant symbolic perturbation that decides cocircular ties, so that
//!   every square of a regular grid is cut along the same diagonal and the result is
//!   unique for a given point set;
//! * [`hilbert`]: insertion order along a Hilbert curve;
//! * [`bowyer_watson`]: the incremental construction with a ghost vertex (no
//!   super-triangle, so no artefacts on the hull), walking point location from the
//!   last created triangle, DFS cavity search with reusable buffers;
//! * `locate`: [`Triangulation::find_simplex`] and the batch
//!   [`Triangulation::find_simplices`] (visibility walks);
//! * `validate`: [`Triangulation::sanity_check`], the test oracle.
//!
//! Degenerate input is normal input: collinear subsets, points on hull edges (they
//! become hull vertices: [`Triangulation::hull`] lists every boundary vertex) and
//! cocircular sets. Exact duplicates are rejected ([`Error::Duplicate`] naming both
//! indices) or merged ([`DuplicatePolicy::Merge`]: the smallest index of each group
//! of equal points represents it; the others belong to no triangle). Fewer than
//! three distinct points give [`Error::TooFewPoints`], all points on one line
//! [`Error::Collinear`].
//!
//! No tolerance is used anywhere: every geometric decision is an exact sign. The
//! predicates run in an exact power-of-two frame ([`crate::geometry::frame`]), so the
//! result is the same at any scale (1e-300 … 1e300); an input whose nonzero coordinates
//! span more than `2^180` (a point at `1e-60` next to one at `1`) is rejected with the
//! index of the point, since no intermediate of the exact predicates may underflow.

pub mod bowyer_watson;
pub mod hilbert;
pub mod kinetic;
mod locate;
pub mod predicates;
mod validate;

use std::borrow::Cow;

use crate::error::check_finite;
use crate::geometry::frame::Frame;
use crate::{Error, Result};
use bowyer_watson::{Builder, Slot, GHOST};
use predicates::lex_cmp;
use rayon::prelude::*;

/// "No triangle" in [`Triangulation::neighbors`] (across a hull edge).
pub const NONE: usize = usize::MAX;

/// What to do with points that coincide exactly.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DuplicatePolicy {
    /// Fail with [`Error::Duplicate`] naming the first duplicated pair: the pair
    /// `(first, second)` with the smallest `second` such that `points[first] ==
    /// points[second]`, `first < second`.
    #[default]
    Reject,
    /// Keep the smallest index of each group of equal points; the others are
    /// recorded in [`Triangulation::merged`] and belong to no triangle.
    Merge,
}

/// A 2D Delaunay triangulation (flat arrays, scipy's layout).
///
/// ```
/// use _core::geometry::delaunay::{Triangulation, NONE};
/// // the unit square plus its centre: four triangles around the centre
/// let pts = [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0], [0.5, 0.5]];
/// let tri = Triangulation::new(&pts).unwrap();
/// assert_eq!(tri.triangles.len(), 4);
/// assert!(tri.triangles.iter().all(|t| t.contains(&4)));
/// assert_eq!(tri.hull.len(), 4);
/// assert_eq!(tri.neighbors.iter().flatten().filter(|&&n| n == NONE).count(), 4);
/// assert_eq!(tri.find_simplex([2.0, 0.5]), None);
/// tri.sanity_check().unwrap();
/// ```
#[derive(Debug, Clone)]
pub struct Triangulation {
    /// The input points, same indexing as the input.
    pub points: Vec<[f64; 2]>,
    /// Vertex indices of each triangle, counter-clockwise.
    pub triangles: Vec<[usize; 3]>,
    /// `neighbors[t][j]` is the triangle across the edge opposite `triangles[t][j]`,
    /// [`NONE`] on the hull.
    pub neighbors: Vec<[usize; 3]>,
    /// Every boundary vertex, counter-clockwise (collinear ones included), starting
    /// at the lexicographically smallest point.
    pub hull: Vec<usize>,
    /// `merged[i]` is the representative of `i` (`i` itself if `i` is not a duplicate).
    pub merged: Vec<usize>,
}

/// The checks every triangulation input passes: at least 3 and fewer than 2³¹ points,
/// all coordinates finite.
///
/// # Errors
/// [`Error::TooFewPoints`], [`Error::InvalidInput`] naming the count or the point.
pub(crate) fn check_count_and_finite(points: &[[f64; 2]]) -> Result<()> {
    let n = points.len();
    if n < 3 {
        return Err(Error::TooFewPoints {
            what: "Delaunay triangulation",
            n,
            need: 3,
        });
    }
    if n >= 1 << 31 {
        return Err(Error::InvalidInput(format!(
            "Delaunay triangulation supports fewer than 2^31 points, got {n}"
        )));
    }
    check_finite(points)
}

impl Triangulation {
    /// Delaunay triangulation of `points`; duplicates are an error.
    ///
    /// # Errors
    /// [`Error::TooFewPoints`], [`Error::NonFinite`], [`Error::Collinear`],
    /// [`Error::Duplicate`], [`Error::InvalidInput`] (`2^31` points or more, or nonzero
    /// coordinates spanning more than `2^180`, see [`crate::geometry::frame`]).
    pub fn new(points: &[[f64; 2]]) -> Result<Self> {
        Self::with_duplicates(points, DuplicatePolicy::Reject)
    }

    /// Delaunay triangulation of `points` with a rule for exact duplicates.
    ///
    /// # Errors
    /// As [`Triangulation::new`]; [`Error::Duplicate`] only under
    /// [`DuplicatePolicy::Reject`].
    pub fn with_duplicates(points: &[[f64; 2]], policy: DuplicatePolicy) -> Result<Self> {
        let (distinct, merged, slots) = Self::slots_along_curve(points, policy, false)?;
        Ok(Self::from_slots(points, &slots, &distinct, merged))
    }

    /// [`Triangulation::new`] of points that are already in the order
    /// [`hilbert::hilbert_order`] gives them, such as the internal labels of
    /// [`crate::particles::ParticleSet::curve_points`]: the same triangulation, without
    /// computing the curve a second time. The order of such points along the curve is
    /// the identity (the curve sorts by a key that depends only on the set of positions,
    /// ties by index, and the labels already follow it), except when the exact frame
    /// rescales the points (coordinates beyond the frame's identity range), where the
    /// curve of the rescaled points is computed as by [`Triangulation::new`].
    ///
    /// # Errors
    /// As [`Triangulation::new`].
    pub(crate) fn new_along_curve(points: &[[f64; 2]]) -> Result<Self> {
        let (distinct, merged, slots) =
            Self::slots_along_curve(points, DuplicatePolicy::Reject, true)?;
        Ok(Self::from_slots(points, &slots, &distinct, merged))
    }

    /// The triangles in *curve labels*: vertex `k` is `points[order[k]]`, `order` the
    /// Hilbert order of the points (which are checked as by [`Triangulation::new`];
    /// duplicates are an error). Counter-clockwise, in no particular order. For builders
    /// that store their nodes along the curve anyway ([`crate::operators::fem::Mesh::delaunay`]).
    ///
    /// # Errors
    /// As [`Triangulation::new`].
    pub(crate) fn along_curve(points: &[[f64; 2]]) -> Result<(Vec<u32>, Vec<[usize; 3]>)> {
        let (order, _, slots) = Self::slots_along_curve(points, DuplicatePolicy::Reject, false)?;
        let triangles = slots
            .par_iter()
            .filter(|s| !s.v.contains(&GHOST))
            .map(|s| s.v.map(|x| x as usize))
            .collect();
        Ok((order, triangles))
    }

    /// Checked input, the distinct points along the curve, the merge map and the
    /// ghost-closed mesh on the distinct points (mesh vertex `k` is `points[distinct[k]]`).
    /// `on_curve`: the points are in their order along the curve (see
    /// [`Triangulation::new_along_curve`]).
    fn slots_along_curve(
        points: &[[f64; 2]],
        policy: DuplicatePolicy,
        on_curve: bool,
    ) -> Result<(Vec<u32>, Vec<usize>, Vec<Slot>)> {
        check_count_and_finite(points)?;
        // Exact power-of-two rescaling: every predicate sign (and the lexicographic order
        // of the perturbation) is the same as for the input, and nothing underflows.
        let frame = Frame::for_predicates(points, &[], "points")?;
        let scaled: Cow<'_, [[f64; 2]]> = if frame.is_identity() {
            Cow::Borrowed(points)
        } else {
            Cow::Owned(frame.points(points))
        };
        let points = &scaled[..];
        let order = if on_curve && frame.is_identity() {
            #[allow(clippy::cast_possible_truncation)] // fewer than 2^31 points (checked)
            let identity: Vec<u32> = (0..points.len() as u32).collect();
            debug_assert_eq!(hilbert::hilbert_order(points), identity, "not on the curve");
            identity
        } else {
            hilbert::hilbert_order(points)
        };
        let (distinct, merged) = deduplicate(points, order, policy)?;
        // Vertex k of the mesh is the k-th point along the curve: neighbours in the
        // mesh are neighbours in memory.
        let sorted: Vec<[f64; 2]> = distinct.iter().map(|&i| points[i as usize]).collect();
        let slots = Builder::build(&sorted)?.into_slots();
        Ok((distinct, merged, slots))
    }

    /// Flat output arrays from the ghost-closed mesh; mesh vertex `k` is
    /// `points[original[k]]`.
    fn from_slots(
        points: &[[f64; 2]],
        slots: &[Slot],
        original: &[u32],
        merged: Vec<usize>,
    ) -> Self {
        let nt = slots.len();
        let mut map = vec![u32::MAX; nt];
        let mut real = 0u32;
        for (t, s) in slots.iter().enumerate() {
            if !s.v.contains(&GHOST) {
                map[t] = real;
                real += 1;
            }
        }
        let real = real as usize;
        let mut triangles = Vec::with_capacity(real);
        let mut neighbors = Vec::with_capacity(real);
        let mut next_on_hull = vec![u32::MAX; points.len()];
        let mut hull_start = NONE;
        for (t, s) in slots.iter().enumerate() {
            let v = s.v;
            if map[t] != u32::MAX {
                triangles.push(v.map(|x| original[x as usize] as usize));
                neighbors.push(s.n.map(|u| {
                    let m = map[u as usize];
                    if m == u32::MAX {
                        NONE
                    } else {
                        m as usize
                    }
                }));
            } else {
                // ghost (a, b, G) up to rotation: hull edge b -> a, counter-clockwise
                let g = v.iter().position(|&x| x == GHOST).unwrap_or(2);
                let a = original[v[(g + 1) % 3] as usize];
                let b = original[v[(g + 2) % 3] as usize] as usize;
                next_on_hull[b] = a;
                if hull_start == NONE || lex_cmp(points[b], points[hull_start]).is_lt() {
                    hull_start = b;
                }
            }
        }
        let mut hull = Vec::new();
        let mut h = hull_start;
        loop {
            hull.push(h);
            let nx = next_on_hull[h];
            if nx == u32::MAX {
                break;
            }
            h = nx as usize;
            if h == hull_start || hull.len() > points.len() {
                break;
            }
        }
        Self {
            points: points.to_vec(),
            triangles,
            neighbors,
            hull,
            merged,
        }
    }

    /// Number of triangles.
    pub fn num_triangles(&self) -> usize {
        self.triangles.len()
    }

    /// Each undirected edge once as `[i, j]` with `i < j`, sorted.
    pub fn edges(&self) -> Vec<[usize; 2]> {
        let mut e: Vec<[usize; 2]> = self
            .triangles
            .par_iter()
            .zip(self.neighbors.par_iter())
            .enumerate()
            .flat_map_iter(|(t, (v, nb))| {
                (0..3)
                    .filter(move |&j| nb[j] == NONE || nb[j] > t)
                    .map(move |j| {
                        let (a, b) = (v[(j + 1) % 3], v[(j + 2) % 3]);
                        [a.min(b), a.max(b)]
                    })
            })
            .collect();
        e.par_sort_unstable();
        e
    }

    /// Vertex adjacency in CSR form `(indptr, indices)`: the Delaunay neighbours of
    /// vertex `i` are `indices[indptr[i]..indptr[i + 1]]`, sorted. Merged duplicates
    /// have no neighbours.
    pub fn vertex_neighbours(&self) -> (Vec<usize>, Vec<usize>) {
        let n = self.points.len();
        let edges = self.edges();
        let mut indptr = vec![0usize; n + 1];
        for &[a, b] in &edges {
            indptr[a + 1] += 1;
            indptr[b + 1] += 1;
        }
        for i in 0..n {
            indptr[i + 1] += indptr[i];
        }
        let mut fill = indptr[..n].to_vec();
        let mut indices = vec![0usize; indptr[n]];
        // Edges are sorted by (a, b): row r first receives the a's of edges (a, r),
        // a < r, in increasing order, then the b's of edges (r, b), b > r, in
        // increasing order, so every row comes out sorted.
        for &[a, b] in &edges {
            indices[fill[a]] = b;
            fill[a] += 1;
            indices[fill[b]] = a;
            fill[b] += 1;
        }
        (indptr, indices)
    }
}

/// Split the Hilbert order into the distinct points to insert and the merge map.
fn deduplicate(
    points: &[[f64; 2]],
    order: Vec<u32>,
    policy: DuplicatePolicy,
) -> Result<(Vec<u32>, Vec<usize>)> {
    let n = points.len();
    let mut merged: Vec<usize> = (0..n).collect();
    // Equal points are adjacent in `order` and sorted by index within their run.
    let same = |i: u32, j: u32| points[i as usize] == points[j as usize];
    if !order.windows(2).any(|w| same(w[0], w[1])) {
        return Ok((order, merged));
    }
    let mut distinct = Vec::with_capacity(n);
    let mut worst: Option<(usize, usize)> = None;
    let mut s = 0;
    while s < n {
        let mut e = s + 1;
        while e < n && same(order[s], order[e]) {
            e += 1;
        }
        // order[s..e] are equal points, sorted by index: order[s] is the smallest.
        let rep = order[s] as usize;
        distinct.push(order[s]);
        if e - s > 1 {
            let second = order[s + 1] as usize;
            if worst.is_none_or(|(_, w)| second < w) {
                worst = Some((rep, second));
            }
            for &i in &order[s + 1..e] {
                merged[i as usize] = rep;
            }
        }
        s = e;
    }
    match (policy, worst) {
        (DuplicatePolicy::Reject, Some((first, second))) => Err(Error::Duplicate { first, second }),
        _ => Ok((distinct, merged)),
    }
}

#[cfg(test)]
mod tests;
