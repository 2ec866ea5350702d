//! Incremental Bowyer–Watson insertion with a ghost vertex.
//!
//! ## Topology
//!
//! The mesh is closed by a *ghost vertex* `G` "at infinity": every hull edge
//! `b → a` of a real counter-clockwise triangle `(b, a, c)` is matched by a ghost
//! triangle `(a, b, G)` on its outer side, so every triangle has three neighbours
//! and the hull needs no special case (Shewchuk, *Triangle*, 1996). Triangles are
//! stored in one flat array of slots: `tri[t].v = [v0, v1, v2]` counter-clockwise
//! and `tri[t].n[j]` = the triangle across the edge opposite `v_j`, i.e. the edge
//! `(v_{j+1}, v_{j+2})`.
//!
//! ## Conflict ("circumcircle contains p")
//!
//! * real triangle `(a, b, c)`: `in_circle_perturbed(a, b, c, p)` (exact, with the
//!   lexicographic symbolic perturbation of [`super::predicates`]);
//! * ghost triangle `(a, b, G)`: its "circumcircle" is the open half-plane left of
//!   `a → b` (outside the hull) plus the open segment `ab`:
//!   `orient2d(a, b, p) > 0`, or `= 0` and `p` strictly between `a` and `b`.
//!
//! These are the limits of the in-circle test as the third vertex goes to
//! infinity; the perturbation does not touch them (it moves the lifting, not the
//! plane). Collinear points on the hull line but outside the segment are *not* in
//! conflict, so collinear hull vertices stay vertices and no flat triangle is made.
//!
//! ## One insertion
//!
//! 1. **Locate**: visibility walk from the last created triangle, crossing the
//!    first edge that has `p` strictly on its outer side (never back across the
//!    edge just crossed; the walk is acyclic on a Delaunay or regular
//!    triangulation, Edelsbrunner 1990, and a step bound guards it). It stops in a
//!    real triangle whose closure contains `p` (that triangle conflicts: `p` is
//!    inside it or on an edge, hence strictly inside the circumcircle) or in a ghost
//!    triangle entered across a hull edge that has `p` strictly outside (conflicts).
//! 2. **Cavity**: depth-first search from that triangle over neighbours in conflict
//!    (a reusable stack, a per-triangle stamp so each triangle is tested once). The
//!    conflict region of a Delaunay (or regular) triangulation is connected and
//!    star-shaped from `p`; its boundary edges are kept with their outer neighbour.
//! 3. **Re-triangulate**: each boundary edge `(x, y)` (cavity on its left) becomes the
//!    triangle `(x, y, p)`, reusing the dead cavity slots first (a cavity of `m`
//!    triangles has `m + 2` boundary edges, so dead slots never pile up). New
//!    triangles are linked to each other through a per-vertex scratch array that
//!    records the new triangle starting at each boundary vertex.
//!
//! Points are inserted along a Hilbert curve ([`super::hilbert`]); the caller
//! permutes them into that order, so vertex `k` is the `k`-th inserted point. The first
//! triangle is the first two points and the first later point not collinear with
//! them; the skipped collinear points are inserted afterwards like any other.

use super::predicates::{in_circle_perturbed, orient2d, strictly_between};
use crate::{Error, Result};

/// The ghost vertex.
pub const GHOST: u32 = u32::MAX;
/// No triangle.
const NO_TRI: u32 = u32::MAX;

/// One triangle slot: vertices, neighbours and the visit stamp in one cache-line
/// half, so a conflict test or a walk step touches one line.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
pub struct Slot {
    /// Vertices, counter-clockwise; `GHOST` for the ghost vertex.
    pub v: [u32; 3],
    /// `n[j]`: triangle across the edge opposite `v[j]`.
    pub n: [u32; 3],
    stamp: u32,
}

/// The triangulation under construction: real and ghost triangles.
pub struct Builder<'a> {
    pts: &'a [[f64; 2]],
    /// Triangle slots (every slot is live: dead cavity slots are reused at once).
    pub tri: Vec<Slot>,
    round: u32,
    stack: Vec<u32>,
    cavity: Vec<u32>,
    /// Boundary edges of the cavity: `(x, y, outer triangle, slot in outer)`.
    boundary: Vec<(u32, u32, u32, u8)>,
    /// Scratch: new triangle whose boundary edge starts at a vertex (`n` = ghost).
    start_of: Vec<u32>,
    /// Last created real triangle (start of the next walk).
    last: u32,
}

#[inline]
fn next(j: usize) -> usize {
    if j == 2 {
        0
    } else {
        j + 1
    }
}
#[inline]
fn prev(j: usize) -> usize {
    if j == 0 {
        2
    } else {
        j - 1
    }
}

impl<'a> Builder<'a> {
    /// Triangulate the points `pts`, inserted in index order (callers sort them
    /// along the Hilbert curve first, so that consecutive vertices are close in the
    /// plane *and* in memory). The points must be finite and pairwise distinct
    /// ([`super::Triangulation::with_duplicates`] guarantees both); duplicates
    /// here would corrupt the mesh.
    ///
    /// # Errors
    /// [`Error::TooFewPoints`], [`Error::Collinear`], [`Error::InvalidInput`] for
    /// `2^31` points or more (the visit stamps count to `2 · 2^31`).
    pub fn build(pts: &'a [[f64; 2]]) -> Result<Self> {
        let m = pts.len();
        if m >= 1 << 31 {
            return Err(Error::InvalidInput(format!("too many points: {m}")));
        }
        if m < 3 {
            return Err(Error::TooFewPoints {
                what: "Delaunay triangulation (distinct points)",
                n: m,
                need: 3,
            });
        }
        let Some(k) = (2..m).find(|&k| orient2d(pts[0], pts[1], pts[k]) != 0.0) else {
            return Err(Error::Collinear { n: m });
        };
        let mut mesh = Builder {
            pts,
            tri: Vec::with_capacity(2 * m + 8),
            round: 0,
            stack: Vec::with_capacity(64),
            cavity: Vec::with_capacity(64),
            boundary: Vec::with_capacity(64),
            start_of: vec![NO_TRI; pts.len() + 1],
            last: 0,
        };
        #[allow(clippy::cast_possible_truncation)]
        {
            mesh.first_triangle(0, 1, k as u32);
            for p in 2..m as u32 {
                if p != k as u32 {
                    mesh.insert(p);
                }
            }
        }
        Ok(mesh)
    }

    /// The triangle slots (real and ghost), releasing the scratch buffers and the
    /// borrow of the points.
    pub fn into_slots(self) -> Vec<Slot> {
        self.tri
    }

    fn p(&self, v: u32) -> [f64; 2] {
        self.pts[v as usize]
    }

    /// The first real triangle and its three ghosts, linked by brute force.
    fn first_triangle(&mut self, a: u32, b: u32, c: u32) {
        let (a, b) = if orient2d(self.p(a), self.p(b), self.p(c)) > 0.0 {
            (a, b)
        } else {
            (b, a)
        };
        let verts = [[a, b, c], [b, a, GHOST], [c, b, GHOST], [a, c, GHOST]];
        self.tri = verts
            .iter()
            .map(|&v| Slot {
                v,
                n: [NO_TRI; 3],
                stamp: 0,
            })
            .collect();
        for t in 0..4 {
            for j in 0..3 {
                let (x, y) = (verts[t][next(j)], verts[t][prev(j)]);
                for (u, w) in verts.iter().enumerate() {
                    for k in 0..3 {
                        if w[next(k)] == y && w[prev(k)] == x {
                            self.tri[t].n[j] = u as u32;
                        }
                    }
                }
            }
        }
        self.last = 0;
    }

    #[inline]
    fn conflict(&self, t: u32, p: [f64; 2]) -> bool {
        let [a, b, c] = self.tri[t as usize].v;
        let ghost_conflict = |a: u32, b: u32| {
            let (pa, pb) = (self.p(a), self.p(b));
            let o = orient2d(pa, pb, p);
            o > 0.0 || (o == 0.0 && strictly_between(pa, pb, p))
        };
        if c == GHOST {
            ghost_conflict(a, b)
        } else if a == GHOST {
            ghost_conflict(b, c)
        } else if b == GHOST {
            ghost_conflict(c, a)
        } else {
            in_circle_perturbed(self.p(a), self.p(b), self.p(c), p)
        }
    }

    #[inline]
    fn is_ghost(&self, t: u32) -> bool {
        self.tri[t as usize].v.contains(&GHOST)
    }

    /// Visibility walk from `self.last` to a triangle in conflict with `p`.
    fn locate(&mut self, p: [f64; 2]) -> u32 {
        let mut t = self.last;
        let mut came = NO_TRI;
        let mut steps = 0usize;
        'walk: loop {
            if self.is_ghost(t) {
                return t;
            }
            steps += 1;
            if steps > self.tri.len() + 8 {
                // Cannot happen on a (perturbed) Delaunay triangulation, whose
                // visibility walk is acyclic; kept as a guard against an endless loop.
                return self.locate_brute(p);
            }
            let Slot { v: tv, n: tn, .. } = self.tri[t as usize];
            for j in 0..3 {
                let nt = tn[j];
                if nt == came {
                    continue;
                }
                if orient2d(self.p(tv[next(j)]), self.p(tv[prev(j)]), p) < 0.0 {
                    came = t;
                    t = nt;
                    continue 'walk;
                }
            }
            return t;
        }
    }

    #[cold]
    fn locate_brute(&self, p: [f64; 2]) -> u32 {
        (0..self.tri.len() as u32)
            .find(|&t| self.conflict(t, p))
            .expect("some triangle always conflicts with a new point")
    }

    /// Insert vertex `v` (not a duplicate of an inserted vertex).
    fn insert(&mut self, v: u32) {
        let p = self.p(v);
        let t0 = self.locate(p);
        self.round += 1;
        let in_cav = 2 * self.round;
        let outside = in_cav + 1;
        self.cavity.clear();
        self.boundary.clear();
        self.stack.clear();
        self.tri[t0 as usize].stamp = in_cav;
        self.cavity.push(t0);
        self.stack.push(t0);
        while let Some(t) = self.stack.pop() {
            let Slot { v: tv, n: tn, .. } = self.tri[t as usize];
            for j in 0..3 {
                let u = tn[j];
                let s = self.tri[u as usize].stamp;
                if s == in_cav {
                    continue;
                }
                if s != outside && self.conflict(u, p) {
                    self.tri[u as usize].stamp = in_cav;
                    self.cavity.push(u);
                    self.stack.push(u);
                } else {
                    self.tri[u as usize].stamp = outside;
                    let k = self.tri[u as usize]
                        .n
                        .iter()
                        .position(|&w| w == t)
                        .expect("neighbour relation is symmetric");
                    self.boundary.push((tv[next(j)], tv[prev(j)], u, k as u8));
                }
            }
        }
        // Re-triangulate: one new triangle (x, y, v) per boundary edge.
        let ghost_slot = self.pts.len();
        let slot = |x: u32| if x == GHOST { ghost_slot } else { x as usize };
        let nb = self.boundary.len();
        let mut last_real = NO_TRI;
        for i in 0..nb {
            let (x, y, outer, k) = self.boundary[i];
            let slot_new = Slot {
                v: [x, y, v],
                n: [NO_TRI, NO_TRI, outer],
                stamp: 0,
            };
            let t = if i < self.cavity.len() {
                let t = self.cavity[i];
                self.tri[t as usize] = slot_new;
                t
            } else {
                self.tri.push(slot_new);
                (self.tri.len() - 1) as u32
            };
            self.tri[outer as usize].n[k as usize] = t;
            self.start_of[slot(x)] = t;
            if x != GHOST && y != GHOST {
                last_real = t;
            }
        }
        for i in 0..nb {
            let (_, y, _, _) = self.boundary[i];
            let t = self.tri_of_boundary(i);
            // (x, y, v): the edge (y, v) is opposite x and shared with (y, z, v),
            // whose edge (v, y) is opposite z.
            let u = self.start_of[slot(y)];
            self.tri[t as usize].n[0] = u;
            self.tri[u as usize].n[1] = t;
        }
        self.last = last_real;
    }

    #[inline]
    fn tri_of_boundary(&self, i: usize) -> u32 {
        if i < self.cavity.len() {
            self.cavity[i]
        } else {
            // the extra slots were pushed in order at the end of `tri`
            let extra = i - self.cavity.len();
            let nb = self.boundary.len();
            (self.tri.len() - (nb - self.cavity.len()) + extra) as u32
        }
    }
}
