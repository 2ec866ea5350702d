//! Kinetic Delaunay triangulation: the triangulation of particles that move a little
//! between two calls, repaired by edge flips instead of rebuilt.
//!
//! ## The mesh
//!
//! [`KineticDelaunay`] keeps the ghost-closed mesh of [`super::bowyer_watson`]: every
//! hull edge `b → a` (counter-clockwise) of a real triangle is matched by a *ghost
//! triangle* `(a, b, G)` with the ghost vertex [`GHOST`] "at infinity", so every
//! triangle has three neighbours and the hull needs no special case. Vertex `v` is
//! particle `v` (the caller's labels); triangles are slots [`Tri`] with
//! counter-clockwise vertices `v` and neighbours `n[j]` across the edge opposite
//! `v[j]`.
//!
//! ## Local Delaunay test (the same predicates as the fresh build)
//!
//! An edge shared by triangles `t` and `u` (opposite vertices `p` in `t`, `w` in `u`) is
//! *locally Delaunay* if
//!
//! * both real: `w` is not inside the circle of `t` under the exact, symbolically
//!   perturbed in-circle test [`super::predicates::in_circle_perturbed`] (the perturbed
//!   sign is alternating, so the test is the same from either side);
//! * one real, one ghost: always (given the real triangle is counter-clockwise, its third
//!   vertex is strictly inside the hull half-plane);
//! * both ghosts: the edge is `x–G` for a hull vertex `x` with hull predecessor `h₋` and
//!   successor `h₊`; it is locally Delaunay iff the hull turns left at `x`
//!   (`orient2d(h₋, x, h₊) > 0`) or goes straight on with `x` strictly between `h₋` and
//!   `h₊` (collinear hull vertices stay vertices, as in the fresh build). A right turn is
//!   flipped: the new real triangle `(h₋, h₊, x)` is counter-clockwise and `x` leaves
//!   the hull. (A hull that folds back on itself cannot occur in a valid mesh; it makes
//!   the repair fail.)
//!
//! These are exactly the conflict tests of Bowyer–Watson (a ghost triangle's "circle" is
//! the open outer half-plane of its hull edge plus the open edge).
//!
//! ## Repair
//!
//! Given the mesh of positions `x` and new positions `x'`:
//!
//! 1. every real triangle must still be strictly counter-clockwise for `x'` (exact
//!    `orient2d`); if one is not (*inverted* by the motion, or degenerate), flips cannot
//!    repair the mesh and it is rebuilt from scratch by Bowyer–Watson
//!    ([`RebuildReason::Inverted`]);
//! 2. Lawson's flip algorithm: every edge with a moved vertex among the four of its two
//!    triangles is tested (in parallel, read-only); the failing ones are flipped
//!    sequentially in slot order, each flip pushing the four outer edges of its
//!    quadrilateral onto a stack that is drained before the next candidate. A flip of a
//!    non-locally-Delaunay edge between two counter-clockwise triangles always has a
//!    strictly convex quadrilateral (a point strictly inside — or, under the
//!    perturbation, on — the circle on the other side of the edge), so every triangle
//!    stays counter-clockwise. Each flip lowers the lifted (perturbed) surface, so the
//!    loop ends; a budget of `4n + 1024` flips guards it ([`RebuildReason::FlipBudget`]);
//! 3. the hull (the ring of ghost triangles) is checked to be a convex polygon winding
//!    exactly once (every turn left or straight, quarter turns counted exactly by
//!    quadrants) ([`RebuildReason::Hull`] otherwise).
//!
//! *Why the result is the fresh build's.* After step 3 every real triangle is positively
//! oriented and the boundary of their union is a convex polygon traversed once, so (by
//! the degree of the piecewise-linear map) every point of the hull is covered exactly
//! once: the mesh is a triangulation of the convex hull whose vertices include every
//! collinear hull point. It is locally Delaunay under the perturbed predicate
//! everywhere, hence globally (Delaunay's lemma; the perturbed triangulation is a
//! regular triangulation with generic infinitesimal weights, for which the same lemma
//! holds). That triangulation is unique, and it is what
//! [`super::Triangulation::new`] builds: the same triangles.
//!
//! Cost: one `orient2d` per triangle and one `incircle` per edge (both answered by the
//! floating-point filter of the adaptive predicates almost always) plus the few flips,
//! against the location walk, cavity search and re-linking of every insertion of a fresh
//! build (`benches/voronoi_sim.rs`).

use rayon::prelude::*;

use super::bowyer_watson::Builder;
use super::hilbert::hilbert_order;
use super::predicates::{in_circle_perturbed, lex_cmp, orient2d, strictly_between};
use super::{check_count_and_finite, Triangulation, NONE};

/// Largest coordinate magnitude the kinetic triangulation accepts: its incircle tests
/// run on the raw coordinates (no rescaling frame), and the exact determinant is a
/// degree-4 polynomial of coordinate differences, so `(2·2^250)^4` stays below
/// `f64::MAX` and the exact expansions never overflow.
pub const MAX_COORDINATE: f64 = 1.809_251_394_333_065_6e75;
use crate::{Error, Result};

/// The ghost vertex "at infinity" in [`Tri::v`].
pub const GHOST: u32 = super::bowyer_watson::GHOST;

/// Slots per parallel work item of the read-only passes.
const CHUNK: usize = 2048;

/// One triangle slot of the ghost-closed mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Tri {
    /// Vertices, counter-clockwise; [`GHOST`] for the ghost vertex.
    pub v: [u32; 3],
    /// `n[j]`: the slot across the edge opposite `v[j]`.
    pub n: [u32; 3],
}

impl Tri {
    /// Whether one vertex is the ghost.
    #[inline]
    #[must_use]
    pub fn is_ghost(&self) -> bool {
        self.v[0] == GHOST || self.v[1] == GHOST || self.v[2] == GHOST
    }
}

/// Why [`KineticDelaunay::update`] built the triangulation from scratch.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RebuildReason {
    /// The first build (or the number of points changed).
    Initial,
    /// A real triangle is no longer strictly counter-clockwise (its vertices, in the
    /// caller's labels).
    Inverted {
        /// The triangle's vertices.
        triangle: [usize; 3],
    },
    /// The flip budget ran out.
    FlipBudget,
    /// After the flips the hull was not a convex polygon winding once.
    Hull,
    /// Deleting and re-inserting the held-back vertices failed (e.g. two points
    /// coincide, or a vertex's link is collinear).
    LocalRepair,
    /// The previous call failed; the mesh was not kept.
    AfterError,
}

/// What one [`KineticDelaunay::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct UpdateReport {
    /// Edges tested in the parallel pass.
    pub checked: usize,
    /// Edges flipped.
    pub flips: usize,
    /// Vertices of inverted triangles, deleted and re-inserted.
    pub reinserted: usize,
    /// `Some` if the triangulation was built from scratch instead.
    pub rebuilt: Option<RebuildReason>,
}

/// Edges tested and edges failing, per chunk of slots: `(slot, a, b)` for the edge
/// `a → b` of the slot.
type ChunkEdges = (usize, Vec<(u32, u32, u32)>);

/// Where a new triangle's edge leads when a vertex is deleted.
#[derive(Debug, Clone, Copy)]
enum Link {
    /// Another new triangle.
    New(u32),
    /// The triangle outside link edge `i`.
    Outer(usize),
}

/// Outcome of the local test of one edge.
enum EdgeTest {
    Legal,
    /// Flip with the neighbour slot and the neighbour's index of the opposite vertex.
    Flip(u32, usize),
    /// The hull folds back at this edge: the mesh is not a valid triangulation.
    Invalid,
}

/// A Delaunay triangulation that follows moving points (see the module docs).
///
/// ```
/// use _core::geometry::delaunay::kinetic::KineticDelaunay;
/// let mut pts: Vec<[f64; 2]> = (0..100)
///     .map(|i| [f64::from(i % 10) + 0.01 * f64::from(i % 7), f64::from(i / 10)])
///     .collect();
/// let mut kin = KineticDelaunay::new(&pts).unwrap();
/// for p in &mut pts {
///     p[0] += 0.05 * p[1]; // a small shear
/// }
/// let report = kin.update(&pts).unwrap();
/// assert!(report.rebuilt.is_none());
/// let mut fresh = _core::geometry::delaunay::Triangulation::new(&pts).unwrap().triangles;
/// let mut mine: Vec<[usize; 3]> = kin.triangles().collect();
/// for t in fresh.iter_mut().chain(mine.iter_mut()) {
///     let k = (0..3).min_by_key(|&k| t[k]).unwrap();
///     t.rotate_left(k);
/// }
/// fresh.sort_unstable();
/// mine.sort_unstable();
/// assert_eq!(mine, fresh);
/// ```
#[derive(Debug, Clone)]
pub struct KineticDelaunay {
    points: Vec<[f64; 2]>,
    tris: Vec<Tri>,
    valid: bool,
    /// Some ghost slot (start of the hull walk).
    ghost_hint: u32,
    moved: Vec<bool>,
    candidates: Vec<(u32, u32, u32)>,
    stack: Vec<(u32, u32, u32)>,
    hull: Vec<u32>,
    /// Positions before the last update.
    prev: Vec<[f64; 2]>,
    /// Local repair: held-back vertices, vertex → slot, free slots, and the insertion's
    /// buffers (visit stamps, new-triangle links).
    bad: Vec<bool>,
    bad_list: Vec<u32>,
    vslot: Vec<u32>,
    free: Vec<u32>,
    stamp: Vec<u32>,
    round: u32,
    start_of: Vec<u32>,
    cav: Vec<u32>,
    bnd: Vec<(u32, u32, u32, u8)>,
    dfs: Vec<u32>,
    made: Vec<u32>,
    /// Fresh builds and flips since construction.
    rebuilds: usize,
    total_flips: usize,
}

#[inline]
fn nx(j: usize) -> usize {
    if j == 2 {
        0
    } else {
        j + 1
    }
}

#[inline]
fn pv(j: usize) -> usize {
    if j == 0 {
        2
    } else {
        j - 1
    }
}

/// Whether `a → b → c` increase cyclically (one of the three rotations is increasing).
#[inline]
fn cyclic_increasing(a: usize, b: usize, c: usize) -> bool {
    let rises = usize::from(a < b) + usize::from(b < c) + usize::from(c < a);
    rises == 2
}

/// Exact quadrant of a non-zero direction, half-open so that every direction has one.
fn quadrant(d: [f64; 2]) -> u32 {
    match (d[0], d[1]) {
        (x, y) if x > 0.0 && y >= 0.0 => 0,
        (x, y) if x <= 0.0 && y > 0.0 => 1,
        (x, y) if x < 0.0 && y <= 0.0 => 2,
        _ => 3,
    }
}

/// Check a point array for the triangulation: length, finiteness, range.
fn check_points(points: &[[f64; 2]]) -> Result<()> {
    check_count_and_finite(points)?;
    if let Some(i) = points
        .iter()
        .position(|p| p[0].abs() > MAX_COORDINATE || p[1].abs() > MAX_COORDINATE)
    {
        return Err(Error::InvalidInput(format!(
            "point {i} = {:?} is beyond ±{MAX_COORDINATE:e}: the exact predicates would overflow",
            points[i]
        )));
    }
    Ok(())
}

impl KineticDelaunay {
    /// The Delaunay triangulation of `points` (a fresh Bowyer–Watson build).
    ///
    /// # Errors
    /// As [`Triangulation::new`]: too few, non-finite, out-of-range, all collinear or
    /// duplicate points.
    pub fn new(points: &[[f64; 2]]) -> Result<Self> {
        let mut k = Self {
            points: Vec::new(),
            tris: Vec::new(),
            valid: false,
            ghost_hint: 0,
            moved: Vec::new(),
            candidates: Vec::new(),
            stack: Vec::new(),
            hull: Vec::new(),
            prev: Vec::new(),
            bad: Vec::new(),
            bad_list: Vec::new(),
            vslot: Vec::new(),
            free: Vec::new(),
            stamp: Vec::new(),
            round: 0,
            start_of: Vec::new(),
            cav: Vec::new(),
            bnd: Vec::new(),
            dfs: Vec::new(),
            made: Vec::new(),
            rebuilds: 0,
            total_flips: 0,
        };
        k.rebuild(points)?;
        k.rebuilds = 0;
        Ok(k)
    }

    /// Number of vertices.
    #[must_use]
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether there are no vertices (never, for a constructed triangulation).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    /// The positions the triangulation is Delaunay for.
    #[must_use]
    pub fn points(&self) -> &[[f64; 2]] {
        &self.points
    }

    /// Every slot of the ghost-closed mesh, real and ghost triangles.
    #[must_use]
    pub fn slots(&self) -> &[Tri] {
        &self.tris
    }

    /// The real triangles (counter-clockwise, caller's labels), in slot order.
    pub fn triangles(&self) -> impl Iterator<Item = [usize; 3]> + '_ {
        self.tris
            .iter()
            .filter(|t| !t.is_ghost())
            .map(|t| t.v.map(|x| x as usize))
    }

    /// Fresh builds done by [`KineticDelaunay::update`] since construction.
    #[must_use]
    pub fn rebuilds(&self) -> usize {
        self.rebuilds
    }

    /// Flips done by [`KineticDelaunay::update`] since construction.
    #[must_use]
    pub fn total_flips(&self) -> usize {
        self.total_flips
    }

    /// Build from scratch for `points` (Bowyer–Watson along the Hilbert curve).
    ///
    /// # Errors
    /// As [`KineticDelaunay::new`]. On error the triangulation is marked invalid and
    /// the next [`KineticDelaunay::update`] builds from scratch again.
    pub fn rebuild(&mut self, points: &[[f64; 2]]) -> Result<()> {
        self.valid = false;
        check_points(points)?;
        let order = hilbert_order(points);
        if order
            .windows(2)
            .any(|w| points[w[0] as usize] == points[w[1] as usize])
        {
            // equal points are adjacent along the curve; let the reference name them
            return Err(Triangulation::new(points)
                .err()
                .unwrap_or(Error::InvalidInput("duplicate points".into())));
        }
        let sorted: Vec<[f64; 2]> = order.iter().map(|&i| points[i as usize]).collect();
        let slots = Builder::build(&sorted)?.into_slots();
        drop(sorted);
        self.tris.clear();
        self.tris.extend(slots.iter().map(|s| Tri {
            v:
                s.v.map(|k| if k == GHOST { GHOST } else { order[k as usize] }),
            n: s.n,
        }));
        self.points.clear();
        self.points.extend_from_slice(points);
        self.ghost_hint = self.tris.iter().position(Tri::is_ghost).unwrap_or(0) as u32;
        self.moved.clear();
        self.moved.resize(points.len(), false);
        self.free.clear();
        self.bad_list.clear();
        self.valid = true;
        self.rebuilds += 1;
        Ok(())
    }

    #[inline]
    fn p(&self, v: u32) -> [f64; 2] {
        self.points[v as usize]
    }

    /// Move the vertices to `points` (same length) and repair the triangulation by flips,
    /// or rebuild it when flips cannot (see the module docs).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a different number of points or coordinates beyond
    /// [`MAX_COORDINATE`], [`Error::NonFinite`], and the errors of a fresh build
    /// (duplicate or collinear points) when one is needed. After an error the next call
    /// builds from scratch.
    pub fn update(&mut self, points: &[[f64; 2]]) -> Result<UpdateReport> {
        if points.len() != self.points.len() {
            return Err(Error::InvalidInput(format!(
                "update: {} points for a triangulation of {}",
                points.len(),
                self.points.len()
            )));
        }
        check_points(points)?;
        let mut report = UpdateReport::default();
        if !self.valid {
            self.rebuild(points)?;
            report.rebuilt = Some(RebuildReason::AfterError);
            return Ok(report);
        }
        std::mem::swap(&mut self.points, &mut self.prev);
        self.points.clear();
        self.points.extend_from_slice(points);
        self.moved
            .par_iter_mut()
            .zip(self.prev.par_iter())
            .zip(points.par_iter())
            .with_min_len(CHUNK)
            .for_each(|((m, old), new)| *m = old != new);
        // 1. orientation of every real triangle
        let this = &*self;
        let inverted: Vec<u32> = this
            .tris
            .par_iter()
            .enumerate()
            .with_min_len(CHUNK)
            .filter(|(_, t)| {
                !t.is_ghost() && orient2d(this.p(t.v[0]), this.p(t.v[1]), this.p(t.v[2])) <= 0.0
            })
            .map(|(t, _)| t as u32)
            .collect();
        if !inverted.is_empty() && !self.revert(&inverted) {
            let triangle = self.tris[inverted[0] as usize].v.map(|x| x as usize);
            self.rebuild(points)?;
            report.rebuilt = Some(RebuildReason::Inverted { triangle });
            return Ok(report);
        }
        // 2. the edges to flip (read-only, parallel)
        let mut candidates = std::mem::take(&mut self.candidates);
        candidates.clear();
        let this = &*self;
        let parts: Vec<ChunkEdges> = this
            .tris
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, chunk)| {
                let mut checked = 0;
                let mut bad = Vec::new();
                for (x, tri) in chunk.iter().enumerate() {
                    let t = (c * CHUNK + x) as u32;
                    for j in 0..3 {
                        if tri.n[j] > t && this.edge_moved(t, j) {
                            checked += 1;
                            if !matches!(this.test_edge(t, j), EdgeTest::Legal) {
                                bad.push((t, tri.v[nx(j)], tri.v[pv(j)]));
                            }
                        }
                    }
                }
                (checked, bad)
            })
            .collect();
        let mut checked = 0;
        for (c, bad) in parts {
            checked += c;
            candidates.extend_from_slice(&bad);
        }
        report.checked = checked;
        // 3. flips, sequentially in slot order
        let budget = 4 * self.points.len() + 1024;
        let mut failed = None;
        for &(t, a, b) in &candidates {
            self.stack.push((t, a, b));
            if let Err(reason) = self.drain(&mut report.flips, budget) {
                failed = Some(reason);
                break;
            }
        }
        self.candidates = candidates;
        if failed.is_none() && !self.hull_ok() {
            failed = Some(RebuildReason::Hull);
        }
        // 4. the vertices held back: delete each and insert it where it moved
        if failed.is_none() && !self.bad_list.is_empty() {
            report.reinserted = self.bad_list.len();
            if !self.reinsert(points) {
                failed = Some(RebuildReason::LocalRepair);
            }
        }
        self.total_flips += report.flips;
        if let Some(reason) = failed {
            self.stack.clear();
            self.rebuild(points)?;
            report.rebuilt = Some(reason);
        }
        Ok(report)
    }

    /// Hold back (at their previous positions) the vertices of the inverted triangles, and
    /// of every triangle that the held-back positions invert in turn, until every real
    /// triangle is counter-clockwise again; `false` if that would hold back more than
    /// [`KineticDelaunay::max_held_back`] vertices.
    fn revert(&mut self, inverted: &[u32]) -> bool {
        let limit = self.max_held_back();
        self.bad.clear();
        self.bad.resize(self.points.len(), false);
        self.bad_list.clear();
        self.fill_vertex_slots();
        let mut queue: Vec<u32> = inverted.to_vec();
        let (mut ring, mut slots) = (Vec::new(), Vec::new());
        while let Some(t) = queue.pop() {
            let tri = self.tris[t as usize];
            if tri.is_ghost()
                || orient2d(self.p(tri.v[0]), self.p(tri.v[1]), self.p(tri.v[2])) > 0.0
            {
                continue;
            }
            for &u in &tri.v {
                if self.bad[u as usize] {
                    continue;
                }
                if self.bad_list.len() >= limit {
                    return false;
                }
                self.bad[u as usize] = true;
                self.bad_list.push(u);
                self.points[u as usize] = self.prev[u as usize];
                self.moved[u as usize] = self.prev[u as usize] != self.points[u as usize];
                ring.clear();
                slots.clear();
                if self
                    .ring(u, self.vslot[u as usize], &mut ring, &mut slots)
                    .is_err()
                {
                    return false;
                }
                queue.extend_from_slice(&slots);
            }
        }
        // every vertex of a triangle touching a held-back one is "moved" for the flips
        for &u in &self.bad_list {
            self.moved[u as usize] = true;
        }
        self.bad_list.sort_unstable();
        true
    }

    /// Most vertices [`KineticDelaunay::update`] deletes and re-inserts before it prefers
    /// a fresh build: `max(64, n / 16)`.
    #[must_use]
    pub fn max_held_back(&self) -> usize {
        (self.points.len() / 16).max(64)
    }

    /// `vslot[v]`: some slot containing `v`.
    fn fill_vertex_slots(&mut self) {
        let mut vs = std::mem::take(&mut self.vslot);
        self.vertex_slots(&mut vs);
        self.vslot = vs;
    }

    /// Delete every held-back vertex and insert it at its new position (in index order).
    fn reinsert(&mut self, points: &[[f64; 2]]) -> bool {
        self.fill_vertex_slots();
        self.stamp.resize(self.tris.len(), 0);
        self.start_of.resize(self.points.len() + 1, u32::MAX);
        let list = std::mem::take(&mut self.bad_list);
        let mut ok = true;
        for &v in &list {
            let Some(hint) = self.delete_vertex(v) else {
                ok = false;
                break;
            };
            self.points[v as usize] = points[v as usize];
            if !self.insert_vertex(v, hint) {
                ok = false;
                break;
            }
        }
        self.bad_list = list;
        self.bad_list.clear();
        ok && self.free.is_empty()
    }

    /// Remove vertex `v` from the (Delaunay) mesh: its star is replaced by the Delaunay
    /// triangles of its link that lie inside the link polygon (they are the triangles of
    /// the triangulation without `v` there, since their circles hold no point of the link
    /// and the link edges are Delaunay edges of the link). Returns a slot next to the hole,
    /// or `None` if the local construction fails (the caller rebuilds).
    fn delete_vertex(&mut self, v: u32) -> Option<u32> {
        let (mut ring, mut rslots) = (Vec::new(), Vec::new());
        self.ring(v, self.vslot[v as usize], &mut ring, &mut rslots)
            .ok()?;
        let m = ring.len();
        // the triangle across each link edge ring[i] → ring[i + 1], and its slot there
        let mut outer = Vec::with_capacity(m);
        for &s in &rslots {
            let tri = self.tris[s as usize];
            let iv = tri.v.iter().position(|&x| x == v)?;
            let o = tri.n[iv];
            let k = self.tris[o as usize].n.iter().position(|&x| x == s)?;
            outer.push((o, k));
        }
        // the new triangles, as (vertices, neighbour or link edge index)
        let mut new: Vec<([u32; 3], [Link; 3])> = Vec::with_capacity(m - 2);
        if m == 3 {
            new.push((
                [ring[0], ring[1], ring[2]],
                [Link::Outer(1), Link::Outer(2), Link::Outer(0)],
            ));
        } else {
            let gpos = ring.iter().position(|&x| x == GHOST);
            let lpos: Vec<usize> = (0..m).filter(|&i| ring[i] != GHOST).collect();
            let lpts: Vec<[f64; 2]> = lpos.iter().map(|&i| self.p(ring[i])).collect();
            let local = Builder::build(&lpts).ok()?.into_slots();
            let pos_of = |x: u32| {
                if x == GHOST {
                    gpos
                } else {
                    Some(lpos[x as usize])
                }
            };
            let inside = |s: &super::bowyer_watson::Slot| -> bool {
                let p: Vec<Option<usize>> = s.v.iter().map(|&x| pos_of(x)).collect();
                let (Some(a), Some(b), Some(c)) = (p[0], p[1], p[2]) else {
                    return false;
                };
                // cyclically increasing positions around the link
                cyclic_increasing(a, b, c)
            };
            let mut map = vec![u32::MAX; local.len()];
            for (ls, sl) in local.iter().enumerate() {
                if inside(sl) {
                    map[ls] = new.len() as u32;
                    new.push((
                        sl.v.map(|x| {
                            if x == GHOST {
                                GHOST
                            } else {
                                ring[lpos[x as usize]]
                            }
                        }),
                        [Link::Outer(0); 3],
                    ));
                }
            }
            if new.len() != m - 2 {
                return None;
            }
            for (ls, sl) in local.iter().enumerate() {
                let me = map[ls];
                if me == u32::MAX {
                    continue;
                }
                for j in 0..3 {
                    let nb = map[sl.n[j] as usize];
                    new[me as usize].1[j] = if nb != u32::MAX {
                        Link::New(nb)
                    } else {
                        // must be a link edge a → b with a = ring[i], b = ring[i + 1]
                        let (a, b) = (new[me as usize].0[nx(j)], new[me as usize].0[pv(j)]);
                        let i = (0..m).find(|&i| ring[i] == a && ring[(i + 1) % m] == b)?;
                        Link::Outer(i)
                    };
                }
            }
        }
        // write the m − 2 triangles into the first star slots, free the last two
        for (q, (verts, links)) in new.iter().enumerate() {
            let s = rslots[q];
            let mut n = [0u32; 3];
            for j in 0..3 {
                n[j] = match links[j] {
                    Link::New(x) => rslots[x as usize],
                    Link::Outer(i) => {
                        let (o, k) = outer[i];
                        self.tris[o as usize].n[k] = s;
                        o
                    }
                };
            }
            self.tris[s as usize] = Tri { v: *verts, n };
            for &x in verts {
                if x != GHOST {
                    self.vslot[x as usize] = s;
                }
            }
            if verts.contains(&GHOST) {
                self.ghost_hint = s;
            }
        }
        self.free.extend_from_slice(&rslots[m - 2..]);
        self.vslot[v as usize] = u32::MAX;
        Some(rslots[0])
    }

    /// The Bowyer–Watson conflict test of slot `t` with the point `p`.
    fn conflict(&self, t: u32, p: [f64; 2]) -> bool {
        let [a, b, c] = self.tris[t as usize].v;
        let ghost = |a: u32, b: u32| {
            let (pa, pb) = (self.p(a), self.p(b));
            let o = orient2d(pa, pb, p);
            o > 0.0 || (o == 0.0 && strictly_between(pa, pb, p))
        };
        if c == GHOST {
            ghost(a, b)
        } else if a == GHOST {
            ghost(b, c)
        } else if b == GHOST {
            ghost(c, a)
        } else {
            in_circle_perturbed(self.p(a), self.p(b), self.p(c), p)
        }
    }

    /// Insert the unlinked vertex `v` at `points[v]` (Bowyer–Watson: visibility walk from
    /// `hint`, cavity of the triangles in conflict, one new triangle per cavity edge).
    /// `false` if `v` coincides with a vertex.
    fn insert_vertex(&mut self, v: u32, hint: u32) -> bool {
        let p = self.p(v);
        // locate: walk to a real triangle whose closure holds p, or a ghost in conflict
        let mut t = hint;
        let mut came = u32::MAX;
        let mut steps = 0usize;
        'walk: loop {
            let tri = self.tris[t as usize];
            if tri.is_ghost() {
                if self.conflict(t, p) {
                    break;
                }
                // a ghost entered across a hull edge that p is not outside of: walk on
                // through its real neighbour
                let g = tri.v.iter().position(|&x| x == GHOST).unwrap_or(2);
                came = t;
                t = tri.n[g];
                continue;
            }
            steps += 1;
            if steps > self.tris.len() + 8 {
                match (0..self.tris.len() as u32)
                    .find(|&s| !self.free.contains(&s) && self.conflict(s, p))
                {
                    Some(s) => {
                        t = s;
                        break;
                    }
                    None => return false,
                }
            }
            for j in 0..3 {
                let nt = tri.n[j];
                if nt == came {
                    continue;
                }
                if orient2d(self.p(tri.v[nx(j)]), self.p(tri.v[pv(j)]), p) < 0.0 {
                    came = t;
                    t = nt;
                    continue 'walk;
                }
            }
            break;
        }
        let t0 = t;
        if self.tris[t0 as usize]
            .v
            .iter()
            .any(|&x| x != GHOST && x != v && self.p(x) == p)
        {
            return false; // a duplicate
        }
        if self.round >= u32::MAX / 2 - 2 {
            self.round = 0;
            self.stamp.iter_mut().for_each(|s| *s = 0);
        }
        self.round += 1;
        let (in_cav, outside) = (2 * self.round, 2 * self.round + 1);
        self.stamp.resize(self.tris.len(), 0);
        let mut cavity = std::mem::take(&mut self.cav);
        let mut boundary = std::mem::take(&mut self.bnd);
        let mut dfs = std::mem::take(&mut self.dfs);
        cavity.clear();
        boundary.clear();
        dfs.clear();
        self.stamp[t0 as usize] = in_cav;
        cavity.push(t0);
        dfs.push(t0);
        while let Some(t) = dfs.pop() {
            let tri = self.tris[t as usize];
            for j in 0..3 {
                let u = tri.n[j];
                let s = self.stamp[u as usize];
                if s == in_cav {
                    continue;
                }
                if s != outside && self.conflict(u, p) {
                    self.stamp[u as usize] = in_cav;
                    cavity.push(u);
                    dfs.push(u);
                } else {
                    self.stamp[u as usize] = outside;
                    let Some(k) = self.tris[u as usize].n.iter().position(|&w| w == t) else {
                        return false;
                    };
                    boundary.push((tri.v[nx(j)], tri.v[pv(j)], u, k as u8));
                }
            }
        }
        // one triangle (x, y, v) per boundary edge
        let ghost_slot = self.points.len();
        let slot_of = |x: u32| if x == GHOST { ghost_slot } else { x as usize };
        let mut made = std::mem::take(&mut self.made);
        made.clear();
        for (i, &(x, y, outer, k)) in boundary.iter().enumerate() {
            let tri = Tri {
                v: [x, y, v],
                n: [u32::MAX, u32::MAX, outer],
            };
            let s = if i < cavity.len() {
                cavity[i]
            } else if let Some(f) = self.free.pop() {
                f
            } else {
                self.tris.push(tri);
                self.stamp.push(0);
                (self.tris.len() - 1) as u32
            };
            self.tris[s as usize] = tri;
            self.tris[outer as usize].n[k as usize] = s;
            self.start_of[slot_of(x)] = s;
            made.push(s);
        }
        // cavity slots beyond the boundary count (never: a cavity of c triangles has c + 2
        // boundary edges) would be dead
        debug_assert!(boundary.len() >= cavity.len());
        for (i, &(_, y, _, _)) in boundary.iter().enumerate() {
            let t = made[i];
            // (x, y, v): the edge (y, v), opposite x, is shared with (y, z, v), whose edge
            // (v, y) is opposite z
            let u = self.start_of[slot_of(y)];
            self.tris[t as usize].n[0] = u;
            self.tris[u as usize].n[1] = t;
            let [x, y, _] = self.tris[t as usize].v;
            for w in [x, y] {
                if w != GHOST {
                    self.vslot[w as usize] = t;
                }
            }
            if x == GHOST || y == GHOST {
                self.ghost_hint = t;
            } else {
                self.vslot[v as usize] = t;
            }
        }
        self.cav = cavity;
        self.bnd = boundary;
        self.dfs = dfs;
        self.made = made;
        self.vslot[v as usize] != u32::MAX
    }

    /// Whether any of the four vertices of the quadrilateral of edge `(t, j)` moved.
    #[inline]
    fn edge_moved(&self, t: u32, j: usize) -> bool {
        let tri = &self.tris[t as usize];
        let mv = |v: u32| v != GHOST && self.moved[v as usize];
        if tri.v.iter().any(|&v| mv(v)) {
            return true;
        }
        let u = &self.tris[tri.n[j] as usize];
        u.v.iter().any(|&v| mv(v))
    }

    /// The local Delaunay test of the edge opposite `v[j]` in slot `t`.
    fn test_edge(&self, t: u32, j: usize) -> EdgeTest {
        let tt = self.tris[t as usize];
        let u = tt.n[j];
        let uu = self.tris[u as usize];
        let Some(k) = (0..3).find(|&k| uu.n[k] == t) else {
            return EdgeTest::Invalid;
        };
        let w = uu.v[k];
        match (tt.is_ghost(), uu.is_ghost()) {
            (false, false) => {
                let [a, b, c] = tt.v.map(|x| self.p(x));
                if in_circle_perturbed(a, b, c, self.p(w)) {
                    EdgeTest::Flip(u, k)
                } else {
                    EdgeTest::Legal
                }
            }
            (true, true) => {
                // rotate both ghosts to (a, b, G): hull edges b → a and d → c
                let rot = |v: [u32; 3]| {
                    let g = v.iter().position(|&x| x == GHOST).unwrap_or(2);
                    (v[nx(g)], v[pv(g)])
                };
                let (a, b) = rot(tt.v);
                let (c, d) = rot(uu.v);
                let (hm, x, hp) = if a == d {
                    (b, a, c)
                } else if b == c {
                    (d, b, a)
                } else {
                    return EdgeTest::Invalid;
                };
                let (pm, px, pp) = (self.p(hm), self.p(x), self.p(hp));
                let o = orient2d(pm, px, pp);
                if o > 0.0 || (o == 0.0 && strictly_between(pm, pp, px)) {
                    EdgeTest::Legal
                } else if o < 0.0 {
                    EdgeTest::Flip(u, k)
                } else {
                    EdgeTest::Invalid
                }
            }
            _ => EdgeTest::Legal,
        }
    }

    /// Drain the stack of edges to re-test, flipping the illegal ones.
    fn drain(
        &mut self,
        flips: &mut usize,
        budget: usize,
    ) -> core::result::Result<(), RebuildReason> {
        while let Some((t, a, b)) = self.stack.pop() {
            let v = self.tris[t as usize].v;
            let Some(j) = (0..3).find(|&j| v[nx(j)] == a && v[pv(j)] == b) else {
                continue; // the edge was flipped away since it was pushed
            };
            match self.test_edge(t, j) {
                EdgeTest::Legal => {}
                EdgeTest::Invalid => return Err(RebuildReason::Hull),
                EdgeTest::Flip(u, k) => {
                    if *flips >= budget {
                        return Err(RebuildReason::FlipBudget);
                    }
                    self.flip(t, j, u, k);
                    *flips += 1;
                }
            }
        }
        Ok(())
    }

    /// Flip the edge opposite `v[j]` of slot `t`, shared with slot `u` (opposite vertex
    /// `u.v[k]`), and push the four outer edges.
    fn flip(&mut self, t: u32, j: usize, u: u32, k: usize) {
        let tt = self.tris[t as usize];
        let uu = self.tris[u as usize];
        let (p, q1, q2) = (tt.v[j], tt.v[nx(j)], tt.v[pv(j)]);
        let w = uu.v[k];
        debug_assert!(uu.v[nx(k)] == q2 && uu.v[pv(k)] == q1);
        let n_t_q1 = tt.n[nx(j)]; // across (q2, p)
        let n_t_q2 = tt.n[pv(j)]; // across (p, q1)
        let n_u_q2 = uu.n[nx(k)]; // across (q1, w)
        let n_u_q1 = uu.n[pv(k)]; // across (w, q2)
        self.tris[t as usize] = Tri {
            v: [p, q1, w],
            n: [n_u_q2, u, n_t_q2],
        };
        self.tris[u as usize] = Tri {
            v: [p, w, q2],
            n: [n_u_q1, n_t_q1, t],
        };
        let relink = |tris: &mut [Tri], x: u32, old: u32, new: u32| {
            if let Some(s) = tris[x as usize].n.iter_mut().find(|s| **s == old) {
                *s = new;
            }
        };
        relink(&mut self.tris, n_u_q2, u, t);
        relink(&mut self.tris, n_t_q1, t, u);
        if self.tris[t as usize].is_ghost() {
            self.ghost_hint = t;
        } else if self.tris[u as usize].is_ghost() {
            self.ghost_hint = u;
        }
        self.stack.push((t, q1, w));
        self.stack.push((t, p, q1));
        self.stack.push((u, w, q2));
        self.stack.push((u, q2, p));
    }

    /// The hull ring: convex, every vertex once, exactly one revolution.
    fn hull_ok(&mut self) -> bool {
        let mut g = self.ghost_hint as usize;
        if g >= self.tris.len() || !self.tris[g].is_ghost() {
            match self.tris.iter().position(Tri::is_ghost) {
                Some(s) => g = s,
                None => return false,
            }
        }
        self.ghost_hint = g as u32;
        self.hull.clear();
        let start = g;
        loop {
            let v = self.tris[g].v;
            let gi = v.iter().position(|&x| x == GHOST).unwrap_or(2);
            // (a, b, G): hull edge b → a; the next ghost is across (G, a), opposite b
            let (a, b) = (v[nx(gi)], v[pv(gi)]);
            if self.hull.is_empty() {
                self.hull.push(b);
            }
            self.hull.push(a);
            g = self.tris[g].n[pv(gi)] as usize;
            if g == start || self.hull.len() > self.points.len() + 1 {
                break;
            }
        }
        if g != start || self.hull.last() != self.hull.first() {
            return false;
        }
        self.hull.pop();
        let h = self.hull.len();
        if h < 3 {
            return false;
        }
        let mut quarter_turns = 0u32;
        for i in 0..h {
            let (a, b, c) = (
                self.p(self.hull[i]),
                self.p(self.hull[(i + 1) % h]),
                self.p(self.hull[(i + 2) % h]),
            );
            let o = orient2d(a, b, c);
            if o < 0.0 || (o == 0.0 && !strictly_between(a, c, b)) {
                return false;
            }
            let d1 = [b[0] - a[0], b[1] - a[1]];
            let d2 = [c[0] - b[0], c[1] - b[1]];
            quarter_turns += (quadrant(d2) + 4 - quadrant(d1)) % 4;
        }
        quarter_turns == 4
    }

    /// For every vertex, one slot containing it (the last in slot order), in `out`
    /// (resized to the number of vertices; a vertex in no slot gets `u32::MAX`).
    pub fn vertex_slots(&self, out: &mut Vec<u32>) {
        out.clear();
        out.resize(self.points.len(), u32::MAX);
        for (t, tri) in self.tris.iter().enumerate() {
            for &v in &tri.v {
                if v != GHOST {
                    out[v as usize] = t as u32;
                }
            }
        }
    }

    /// The neighbours of vertex `v` in counter-clockwise order (the ghost [`GHOST`]
    /// between the two hull neighbours of a hull vertex), walking from slot `start`
    /// (which must contain `v`), appended to `ring`, with the slot of the triangle
    /// `(v, ring[i], ring[i + 1])` appended to `slots`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] if `start` does not contain `v`.
    pub fn ring(
        &self,
        v: u32,
        start: u32,
        ring: &mut Vec<u32>,
        slots: &mut Vec<u32>,
    ) -> Result<()> {
        let mut t = start;
        let limit = self.tris.len();
        for _ in 0..limit {
            let tri = &self.tris[t as usize];
            let Some(i) = tri.v.iter().position(|&x| x == v) else {
                return Err(Error::InvalidInput(format!(
                    "slot {t} does not contain vertex {v}"
                )));
            };
            ring.push(tri.v[nx(i)]);
            slots.push(t);
            // next counter-clockwise: across the edge (v, v[i + 2]), opposite v[i + 1]
            t = tri.n[nx(i)];
            if t == start {
                return Ok(());
            }
        }
        Err(Error::InvalidInput(format!(
            "the star of vertex {v} does not close"
        )))
    }

    /// The triangulation in the flat layout of [`Triangulation`] (allocates; for tests
    /// and one-off use).
    #[must_use]
    pub fn to_triangulation(&self) -> Triangulation {
        let mut map = vec![NONE; self.tris.len()];
        let mut triangles = Vec::new();
        for (t, tri) in self.tris.iter().enumerate() {
            if !tri.is_ghost() {
                map[t] = triangles.len();
                triangles.push(tri.v.map(|x| x as usize));
            }
        }
        let neighbors = self
            .tris
            .iter()
            .filter(|t| !t.is_ghost())
            .map(|tri| tri.n.map(|u| map[u as usize]))
            .collect();
        let n = self.points.len();
        let mut next = vec![NONE; n];
        let mut start = NONE;
        for tri in self.tris.iter().filter(|t| t.is_ghost()) {
            let g = tri.v.iter().position(|&x| x == GHOST).unwrap_or(2);
            let (a, b) = (tri.v[nx(g)] as usize, tri.v[pv(g)] as usize);
            next[b] = a;
            if start == NONE || lex_cmp(self.points[b], self.points[start]).is_lt() {
                start = b;
            }
        }
        let mut hull = Vec::new();
        let mut h = start;
        while h != NONE && hull.len() <= n {
            hull.push(h);
            h = next[h];
            if h == start {
                break;
            }
        }
        Triangulation {
            points: self.points.clone(),
            triangles,
            neighbors,
            hull,
            merged: (0..n).collect(),
        }
    }
}

#[cfg(test)]
mod tests;
