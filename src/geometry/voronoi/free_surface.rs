//! Voronoi cells closed at a free surface by a disk around each particle, with exact
//! volume derivatives (document §4.3.1 eq. 4.14, §5.1, §8.1; docs/voronoi-free-surface.md).
//!
//! # The closure
//!
//! At a free surface the Voronoi cells of the outermost particles are unbounded (or, inside
//! a tank, reach the far walls). Each cell is closed by intersecting it with a disk of radius
//! `R_a = η h_a` around its own particle, and optionally with a box `B` (the walls):
//!
//! ```text
//!   C_a = Vor_a ∩ D(r_a, R_a) [∩ B],      V_a = |C_a|.
//! ```
//!
//! `h_a` is a fixed length per particle given by the caller (the initial spacing); the disk
//! moves rigidly with `r_a`. An interior cell all of whose Voronoi vertices lie within
//! `R_a` (and inside `B`) is untouched: identical to the plain dual. On a square lattice of
//! spacing `s` the farthest Voronoi vertex is at `s/√2 ≈ 0.71 s`, on a hexagonal one at
//! `s/√3 ≈ 0.58 s`, and a disordered fluid has some further out; `η = 1` (`R_a` = one
//! spacing) leaves a lattice interior untouched and cuts only the occasional far vertex of
//! a disordered one (a tiny sliver, consistently, with its derivative). A larger `η` makes
//! free-surface cells larger: the top cell of a square-lattice column has
//! `V = s²/2 + (s/2)√(R² − s²/4) + R² asin(s/2R)`, i.e. `1.15 s²` at `η = 0.71`,
//! `1.46 s²` at `η = 1`, `1.72 s²` at `η = 1.5` (tested). Use `η ≈ 1`; see
//! docs/voronoi-free-surface.md for the comparison with "air" particles and why the disk
//! was chosen.
//!
//! With equal radii a point `x` belongs to `C_a` iff `a` is its nearest particle and
//! `|x − r_a| ≤ R`, so the cells tile `(∪_a D(r_a, R)) [∩ B]` exactly: `Σ_a V_a` is the area
//! of the union of the disks (tested against an independent arc-interval computation).
//! With unequal radii they tile `{x : |x − r_{a(x)}| ≤ R_{a(x)}}`, `a(x)` the nearest
//! particle.
//!
//! # Derivatives
//!
//! `V_a` is the area of a region bounded by pieces of three kinds of curve: faces (pieces of
//! the bisectors `|x − r_a| = |x − r_b|`), arcs of `∂D(r_a, R_a)` and wall segments. When
//! the particles move, the area changes by the flux of the boundary's normal velocity
//! (Reynolds' transport theorem in the plane): `dV_a = ∮_{∂C_a} (δx·n) dl`. Corners —
//! face–face (Voronoi vertices), face–arc, arc–wall, face–wall — have no length and
//! contribute nothing at first order, so only the normal velocity of each smooth piece is
//! needed:
//!
//! * **face `a|b`**: with `f(x) = |x − r_a|² − |x − r_b|²` (`f < 0` in cell `a`),
//!   `∇_x f = 2 r_ab u_ab`, `∂f/∂r_a = −2(x − r_a)`, `∂f/∂r_b = 2(x − r_b)`, so the face
//!   moves outwards (along `u_ab`) by `(x − r_a)·δr_a / r_ab` and by `(r_b − x)·δr_b / r_ab`;
//! * **arc of `∂D(r_a, R_a)`**: it translates with `r_a` (normal velocity `δr_a·n`) and does
//!   not depend on any other particle;
//! * **wall**: fixed.
//!
//! Integrating over the part of the face that bounds `C_a` — the face clipped by `D_a` (and
//! `B`), of length `A_ab` and midpoint `x̄_ab`, `c_ab = x̄_ab − (r_a + r_b)/2` — gives
//!
//! ```text
//!   ∂V_a/∂r_b = (1/r_ab) ∫_{face ∩ C_a} (r_b − x) dl = A_ab (u_ab/2 − c_ab/r_ab)        (b ≠ a)
//!   ∂V_a/∂r_a = Σ_b A_ab (u_ab/2 + c_ab/r_ab) + ∫_{arcs of C_a} n dl
//! ```
//!
//! the document's §5.1 formula with the clipped face, plus the arcs. For an arc from `X` to
//! `Y` (counter-clockwise) `∫ n dl = J⁻¹(Y − X) = (Y_y − X_y, X_x − Y_x)`: an arc pushes
//! like its chord. In the face parameter `x(t) = r_a + d/2 + t J d` (`d = r_b − r_a`,
//! `J d = (−d_y, d_x)`), a piece `t ∈ [t₀, t₁]` has `A_ab = (t₁ − t₀) r_ab` and
//! `c_ab = t̄ J d`, so `∂V_a/∂r_b = (t₁ − t₀)(d/2 − t̄ J d)` with no square root.
//!
//! *Which part of each face.* The unclipped face runs between the circumcentres of the two
//! Delaunay triangles of the edge, `t(c) = e·(e − d) / (2 d × e)` (`e = r_c − r_a`; `±∞` at a
//! ghost triangle on the hull); the box clips it to an interval (Liang–Barsky), and the disk
//! `D_a` to `|t| ≤ τ_a = √(R_a²/r_ab² − 1/4)` (empty if `r_ab ≥ 2R_a`), because
//! `|x(t) − r_a|² = r_ab²/4 + t² r_ab²`. The cell of `b` sees the same face clipped by
//! `D_b` instead (`τ_b`; the same points when `R_a = R_b`), which gives `∂V_b/∂r_a` from
//! `a`'s side without looking at `b`'s cell:
//! `∂V_b/∂r_a = −(t₁ᵇ − t₀ᵇ)(d/2 + t̄ᵇ J d)` (in `a`'s parameter).
//!
//! *The cases.* (i) A cell entirely inside its disk (every Voronoi vertex within `R_a`) has
//! no arc: the plain dual's formulas. (ii) A face partly cut by the disk: its piece is
//! `[max(t_r, −τ), min(t_l, τ)]`, and an arc starts where it leaves the disk. (iii) A circle
//! cut by several faces: the pieces, in counter-clockwise order around the particle (the
//! Delaunay fan order), alternate with arcs wherever consecutive pieces do not meet at a
//! Voronoi vertex inside the disk; a cell can have several arcs. (iv) A face entirely
//! outside the disk (`r_ab ≥ 2R_a`, or both circumcentres beyond `τ` on one side) is empty:
//! `∂V_a/∂r_b = 0`. (v) Degenerate: a face *tangent* to the disk (`r_ab = 2R_a`, `τ = 0`)
//! has a single point, zero length and no contribution — `V_a` stays C¹ there because the
//! piece length `2τ r_ab` → 0 continuously; a Voronoi vertex *exactly on* the circle makes
//! the junction and the arc between two pieces both of zero length, so either reading gives
//! the same area and derivative. The derivatives are continuous across every such event, but
//! only Hölder-½ at a tangency (the chord grows like the square root of the overlap), so
//! finite differences converge slowly right there.
//!
//! *Translation invariance.* Without walls, `Σ_a ∂V_b/∂r_a = 0` for every cell `b` (moving
//! every particle together moves every disk and bisector rigidly), which is
//! `∮_{∂C_b} n dl = 0`: the faces' `A u` plus the arcs' chords close the cell. Through
//! eq. 4.14, `F_a = Σ_b p_b ∂V_b/∂r_a`, this conserves linear momentum (`Σ_a F_a = 0`), and
//! rotation invariance (`Σ_a r_a × ∂V_b/∂r_a = 0`) angular momentum; energy is conserved
//! because the forces are the exact gradient of `Σ_b U(V_b)`. Walls break both momentum
//! laws (their reaction), as in the box closure.
//!
//! # Moments
//!
//! Each cell also gives its first and polar second moments about its particle,
//! `M_a = ∫_{C_a} (x − r_a) dx` and `J_a = ∫_{C_a} |x − r_a|² dx`, from the same pieces as
//! the area: a triangle `(r_a, X, Y)` adds `|T|(X + Y)/3` and `|T|(|X|² + X·Y + |Y|²)/6`,
//! a disk sector of angle `ψ` from `X` to `Y` adds `(R_a²/3) J⁻¹(Y − X)` (its arc vector)
//! and `R_a⁴ψ/4`. With equal radii the functional `G = Σ_b (J_b − R²V_b)` has
//! `∂G/∂r_a = −2 M_a`: by the same transport argument as the areas, the integrands
//! `|x − r_b|² − R²` of two cells agree on their common face (the bisector) and vanish on
//! the arcs, so only the interior term `−2 ∫_{C_a} (x − r_a) dx` is left (tested by central
//! differences, with disks, walls and periodic cells).
//!
//! # Computing a cell
//!
//! Faces always come from the fan (O(1) per neighbour). The area and the arcs:
//!
//! * **fan path** (no wall can touch the cell: no box, or `D_a ⊂ B`, or no disk and no face
//!   clipped by the box): `V_a = Σ_pieces ½ X×Y + Σ_junctions ½ Y_k×X_{k+1} +
//!   Σ_arcs ½R_a²ψ`, with the arc angles `ψ` from `atan2`; at most one arc exceeds π, and
//!   the angles of all pieces, junctions and arcs must add up to 2π, which fixes the one that
//!   wraps. The arc vector is `Σ_arcs J⁻¹(X_{k+1} − Y_k)`. A particle with no face piece at
//!   all is alone in its disk: `V_a = πR_a²`.
//! * **polygon path** (a wall may cut the cell): the cell is clipped as a polygon out of
//!   `B ∩ [r_a ± R_a]²` by the neighbours' half-planes (module `clip`), then intersected
//!   with the disk edge by edge from the particle: the part of an edge inside the disk adds a
//!   triangle (and, on a wall, its `ℓ n` to the wall vector), a part outside adds the sector
//!   it subtends (< π, the polygon is convex and contains the particle) and its arc.

use super::clip::{Polygon, WALL};
use super::Rect;

mod outline;
pub(crate) use outline::Outline;

/// Tag of a polygon edge on the disk's bounding square (outside the disk; not a wall).
const SQUARE: usize = usize::MAX - 1;

/// One Delaunay neighbour `b` of the cell's particle `a`, in counter-clockwise fan order,
/// in coordinates relative to `r_a`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct FanEdge {
    /// `r_b − r_a`.
    pub(crate) d: [f64; 2],
    /// Third vertex of the triangle on the left of `a → b` (`None`: the ghost, hull side).
    pub(crate) left: Option<[f64; 2]>,
    /// Third vertex of the triangle on the right of `a → b`.
    pub(crate) right: Option<[f64; 2]>,
    /// `R_b²` (`+∞`: no disk).
    pub(crate) rb2: f64,
}

/// What a closed cell contributes besides its per-face derivatives.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub(crate) struct CellGeometry {
    /// `V_a`.
    pub(crate) area: f64,
    /// `∂V_a/∂r_a`.
    pub(crate) diag: [f64; 2],
    /// `∫ n dl` over the arcs of the cell (zero for a cell inside its disk).
    pub(crate) arc: [f64; 2],
    /// `Σ ℓ n` over the wall pieces of the cell.
    pub(crate) wall: [f64; 2],
    /// First moment about the particle, `M_a = ∫_{C_a} (x − r_a) dx = V_a (x̄_a − r_a)`.
    pub(crate) moment: [f64; 2],
    /// Polar second moment about the particle, `J_a = ∫_{C_a} |x − r_a|² dx`.
    pub(crate) inertia: f64,
    /// The cell has an arc (its particle is on the free surface).
    pub(crate) surface: bool,
    /// The area came from the polygon path.
    pub(crate) polygon: bool,
}

/// A face piece `X → Y` (relative to `r_a`) and whether its ends were cut by the disk.
#[derive(Debug, Clone, Copy)]
struct Piece {
    x: [f64; 2],
    y: [f64; 2],
    cut_start: bool,
    cut_end: bool,
}

/// Reusable buffers of [`closed_cell`].
#[derive(Debug, Default)]
pub(crate) struct CellScratch {
    pieces: Vec<Piece>,
    poly: Polygon,
}

/// The cell is unbounded: no disk, no box, and a hull particle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Unbounded;

#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

#[inline]
fn dot(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[0] + a[1] * b[1]
}

/// `J⁻¹ v = (v_y, −v_x)`: length × outward normal of a counter-clockwise boundary piece
/// with chord `v`.
#[inline]
fn rot(v: [f64; 2]) -> [f64; 2] {
    [v[1], -v[0]]
}

/// Add the triangle `(0, x, y)` (signed) to the area, first and polar second moments:
/// `|T| = ½ x×y`, `∫_T x = |T|(x + y)/3`, `∫_T |x|² = |T|(|x|² + x·y + |y|²)/6`.
#[inline]
fn add_triangle(x: [f64; 2], y: [f64; 2], area: &mut f64, g: &mut CellGeometry) {
    let t = 0.5 * cross(x, y);
    *area += t;
    g.moment[0] += t * (x[0] + y[0]) / 3.0;
    g.moment[1] += t * (x[1] + y[1]) / 3.0;
    g.inertia += t * (dot(x, x) + dot(x, y) + dot(y, y)) / 6.0;
}

/// Counter-clockwise angle from `x` to `y` in `(−π, π]`.
#[inline]
fn angle(x: [f64; 2], y: [f64; 2]) -> f64 {
    cross(x, y).atan2(dot(x, y))
}

/// `t` of the circumcentre of `(0, d, e)` on the bisector `d/2 + t J d`.
#[inline]
pub(crate) fn circ_t(d: [f64; 2], e: [f64; 2]) -> f64 {
    let num = e[0] * (e[0] - d[0]) + e[1] * (e[1] - d[1]);
    let den = 2.0 * (d[0] * e[1] - d[1] * e[0]);
    num / den
}

/// Clip `x(t) = m + t j`, `t ∈ [lo, hi]`, to `[b0, b1]` on one axis (Liang–Barsky).
#[inline]
fn clip_axis(m: f64, j: f64, b0: f64, b1: f64, lo: &mut f64, hi: &mut f64) {
    if j == 0.0 {
        if m < b0 || m > b1 {
            *lo = f64::INFINITY;
            *hi = f64::NEG_INFINITY;
        }
    } else {
        let (s0, s1) = ((b0 - m) / j, (b1 - m) / j);
        let (s0, s1) = if j > 0.0 { (s0, s1) } else { (s1, s0) };
        *lo = lo.max(s0);
        *hi = hi.min(s1);
    }
}

/// `[lo, hi] ∩ [−τ, τ]`, `τ = √(R²/r² − 1/4)`, and whether each end was cut; empty
/// (`hi ≤ lo`) if the disk does not reach the bisector.
#[inline]
fn disk_clip(lo: f64, hi: f64, big_r2: f64, r2: f64) -> (f64, f64, bool, bool) {
    if big_r2 == f64::INFINITY {
        return (lo, hi, false, false);
    }
    let q = big_r2 / r2 - 0.25;
    if q <= 0.0 {
        return (0.0, 0.0, false, false);
    }
    let tau = q.sqrt();
    (lo.max(-tau), hi.min(tau), -tau > lo, tau < hi)
}

/// The closed cell of a particle from its fan (see the module docs).
///
/// `fan` lists the Delaunay neighbours in counter-clockwise order (coordinates relative to
/// the particle); `ra2 = R_a²` (`+∞`: no disk); `walls` is the box relative to the particle.
/// Writes `∂V_a/∂r_b` to `w_out[k]` and `∂V_b/∂r_a` to `w_in[k]` for the `k`-th fan edge,
/// and, given an `outline`, the cell's polygon into it (the pieces integrated here, the arcs
/// as chords; module [`outline`]).
pub(crate) fn closed_cell(
    fan: &[FanEdge],
    ra2: f64,
    walls: Option<Rect>,
    scratch: &mut CellScratch,
    w_out: &mut [[f64; 2]],
    w_in: &mut [[f64; 2]],
    mut outline: Option<&mut Outline>,
) -> Result<CellGeometry, Unbounded> {
    if let Some(o) = outline.as_deref_mut() {
        o.begin(ra2);
    }
    let pieces = &mut scratch.pieces;
    pieces.clear();
    let mut g = CellGeometry::default();
    let mut box_clipped = false;
    for (k, e) in fan.iter().enumerate() {
        let d = e.d;
        let r2 = dot(d, d);
        let jd = [-d[1], d[0]];
        let half = [0.5 * d[0], 0.5 * d[1]];
        let t_lo = e.right.map_or(f64::NEG_INFINITY, |q| circ_t(d, q));
        let t_hi = e.left.map_or(f64::INFINITY, |q| circ_t(d, q));
        let (mut lo, mut hi) = (t_lo, t_hi);
        if let Some(b) = walls {
            clip_axis(half[0], jd[0], b.x0, b.x1, &mut lo, &mut hi);
            clip_axis(half[1], jd[1], b.y0, b.y1, &mut lo, &mut hi);
            box_clipped |= lo > t_lo || hi < t_hi;
        }
        let (la, ha, cut_start, cut_end) = disk_clip(lo, hi, ra2, r2);
        w_out[k] = [0.0; 2];
        if ha > la {
            if !(la.is_finite() && ha.is_finite()) {
                return Err(Unbounded);
            }
            let len = ha - la;
            let tm = 0.5 * (la + ha);
            w_out[k] = [len * (half[0] - tm * jd[0]), len * (half[1] - tm * jd[1])];
            g.diag[0] += len * (half[0] + tm * jd[0]);
            g.diag[1] += len * (half[1] + tm * jd[1]);
            pieces.push(Piece {
                x: [half[0] + la * jd[0], half[1] + la * jd[1]],
                y: [half[0] + ha * jd[0], half[1] + ha * jd[1]],
                cut_start,
                cut_end,
            });
        }
        let (lb, hb, _, _) = disk_clip(lo, hi, e.rb2, r2);
        w_in[k] = [0.0; 2];
        if hb > lb {
            if !(lb.is_finite() && hb.is_finite()) {
                return Err(Unbounded);
            }
            let len = hb - lb;
            let tm = 0.5 * (lb + hb);
            w_in[k] = [-len * (half[0] + tm * jd[0]), -len * (half[1] + tm * jd[1])];
        }
    }
    let use_polygon = walls.is_some_and(|b| {
        if ra2 == f64::INFINITY {
            box_clipped
        } else {
            let r = ra2.sqrt();
            !(b.x0 <= -r && b.x1 >= r && b.y0 <= -r && b.y1 >= r)
        }
    });
    if use_polygon {
        let b = walls.unwrap_or(Rect::new(0.0, 0.0, 0.0, 0.0));
        polygon_cell(
            fan,
            ra2,
            b,
            &mut scratch.poly,
            &mut g,
            outline.as_deref_mut(),
        );
    } else {
        fan_cell(&scratch.pieces, ra2, &mut g, outline.as_deref_mut())?;
    }
    if let Some(o) = outline {
        o.finish();
    }
    g.diag[0] += g.arc[0];
    g.diag[1] += g.arc[1];
    Ok(g)
}

/// Area and arcs from the face pieces (no wall touches the cell).
fn fan_cell(
    pieces: &[Piece],
    ra2: f64,
    g: &mut CellGeometry,
    outline: Option<&mut Outline>,
) -> Result<(), Unbounded> {
    let m = pieces.len();
    if m == 0 {
        if ra2 == f64::INFINITY {
            return Err(Unbounded);
        }
        g.area = std::f64::consts::PI * ra2;
        g.inertia = 0.5 * std::f64::consts::PI * ra2 * ra2;
        g.surface = true;
        if let Some(o) = outline {
            o.arc([1.0, 0.0], 2.0 * std::f64::consts::PI);
        }
        return Ok(());
    }
    let mut area = 0.0;
    let mut any_gap = false;
    for k in 0..m {
        let p = &pieces[k];
        add_triangle(p.x, p.y, &mut area, g);
        let q = &pieces[(k + 1) % m];
        if p.cut_end || q.cut_start {
            any_gap = true;
        } else {
            add_triangle(p.y, q.x, &mut area, g);
        }
    }
    // the arc that wraps past π (if any), found below
    let mut wraps = None;
    if any_gap {
        if ra2 == f64::INFINITY {
            return Err(Unbounded);
        }
        // every angle around the particle; the arcs' from atan2, one of them may wrap
        let mut total = 0.0;
        let mut arcs = 0.0;
        let mut most_negative = (f64::INFINITY, 0);
        let mut arc = [0.0; 2];
        for k in 0..m {
            let p = &pieces[k];
            let q = &pieces[(k + 1) % m];
            total += angle(p.x, p.y);
            let psi = angle(p.y, q.x);
            total += psi;
            if p.cut_end || q.cut_start {
                arcs += psi;
                if psi < most_negative.0 {
                    most_negative = (psi, k);
                }
                let c = rot([q.x[0] - p.y[0], q.x[1] - p.y[1]]);
                arc[0] += c[0];
                arc[1] += c[1];
            }
        }
        if total < std::f64::consts::PI {
            // the largest arc exceeds π: its atan2 angle is the most negative one
            debug_assert!(most_negative.0 <= 0.0);
            arcs += 2.0 * std::f64::consts::PI;
            wraps = Some(most_negative.1);
        }
        area += 0.5 * ra2 * arcs;
        // a sector of angle ψ from X to Y on the circle: ∫ x = (R²/3) J⁻¹(Y − X) (its arc
        // vector), ∫ |x|² = R⁴ψ/4
        g.moment[0] += ra2 / 3.0 * arc[0];
        g.moment[1] += ra2 / 3.0 * arc[1];
        g.inertia += 0.25 * ra2 * ra2 * arcs;
        g.arc = arc;
        g.surface = true;
    }
    g.area = area;
    if let Some(o) = outline {
        for k in 0..m {
            let p = &pieces[k];
            let q = &pieces[(k + 1) % m];
            o.straight(p.x, p.y);
            if p.cut_end || q.cut_start {
                let turn = if wraps == Some(k) {
                    2.0 * std::f64::consts::PI
                } else {
                    0.0
                };
                o.arc(p.y, angle(p.y, q.x) + turn);
            }
        }
    }
    Ok(())
}

/// Area, arcs and wall vector of a cell that a wall may cut: the polygon clipped out of
/// `walls ∩ [±R_a]²`, then intersected with the disk edge by edge.
fn polygon_cell(
    fan: &[FanEdge],
    ra2: f64,
    walls: Rect,
    poly: &mut Polygon,
    g: &mut CellGeometry,
    mut outline: Option<&mut Outline>,
) {
    g.polygon = true;
    let r = ra2.sqrt();
    let side = |w: f64, s: f64, lower: bool| -> (f64, usize) {
        if (lower && w >= s) || (!lower && w <= s) {
            (w, WALL)
        } else {
            (s, SQUARE)
        }
    };
    let (x0, t_left) = side(walls.x0, -r, true);
    let (x1, t_right) = side(walls.x1, r, false);
    let (y0, t_bottom) = side(walls.y0, -r, true);
    let (y1, t_top) = side(walls.y1, r, false);
    // the box with its supporting lines, then the edge tags (wall or disk square)
    poly.reset_rect(x0, y0, x1, y1);
    poly.tag.clear();
    poly.tag
        .extend_from_slice(&[t_bottom, t_right, t_top, t_left]);
    for (k, e) in fan.iter().enumerate() {
        if dot(e.d, e.d) > 4.0 * ra2 {
            continue; // its bisector lies outside the disk
        }
        poly.clip_towards([0.0; 2], e.d, k);
    }
    let nv = poly.v.len();
    if ra2 == f64::INFINITY {
        g.area = poly.area();
        let mut area = 0.0;
        for i in 0..nv {
            let (p, q) = poly.edge(i);
            add_triangle(p, q, &mut area, g);
            if poly.tag[i] == WALL {
                let c = rot([q[0] - p[0], q[1] - p[1]]);
                g.wall[0] += c[0];
                g.wall[1] += c[1];
            }
        }
        if let Some(o) = outline {
            o.polygon(&poly.v);
        }
        return;
    }
    let mut area = 0.0;
    let mut sectors = 0.0;
    let mut sector =
        |x: [f64; 2], y: [f64; 2], g: &mut CellGeometry, o: &mut Option<&mut Outline>| {
            let psi = angle(x, y);
            if psi != 0.0 {
                sectors += psi;
                if let Some(o) = o {
                    o.arc(x, psi);
                }
                let (nx, ny) = (dot(x, x).sqrt(), dot(y, y).sqrt());
                let c = rot([r * (y[0] / ny - x[0] / nx), r * (y[1] / ny - x[1] / nx)]);
                g.arc[0] += c[0];
                g.arc[1] += c[1];
                g.moment[0] += ra2 / 3.0 * c[0];
                g.moment[1] += ra2 / 3.0 * c[1];
                g.surface = true;
            }
        };
    for i in 0..nv {
        let (p, q) = poly.edge(i);
        let dir = [q[0] - p[0], q[1] - p[1]];
        let a2 = dot(dir, dir);
        if a2 == 0.0 {
            continue;
        }
        let tag = poly.tag[i];
        let b = dot(p, dir);
        let c = dot(p, p) - ra2;
        let disc = b * b - a2 * c;
        if tag == SQUARE || disc <= 0.0 {
            sector(p, q, g, &mut outline);
            continue;
        }
        // roots of a2 t² + 2 b t + c = 0 without cancellation
        let sq = disc.sqrt();
        let qq = -(b + sq.copysign(b));
        let (t0, t1) = {
            let (u, v) = (qq / a2, if qq == 0.0 { 0.0 } else { c / qq });
            if u < v {
                (u, v)
            } else {
                (v, u)
            }
        };
        let (s0, s1) = (t0.max(0.0), t1.min(1.0));
        if s0 >= s1 {
            sector(p, q, g, &mut outline);
            continue;
        }
        let x = [p[0] + s0 * dir[0], p[1] + s0 * dir[1]];
        let y = [p[0] + s1 * dir[0], p[1] + s1 * dir[1]];
        if s0 > 0.0 {
            sector(p, x, g, &mut outline);
        }
        add_triangle(x, y, &mut area, g);
        if let Some(o) = outline.as_deref_mut() {
            o.straight(x, y);
        }
        if tag == WALL {
            let c = rot([y[0] - x[0], y[1] - x[1]]);
            g.wall[0] += c[0];
            g.wall[1] += c[1];
        }
        if s1 < 1.0 {
            sector(y, q, g, &mut outline);
        }
    }
    g.area = area + 0.5 * ra2 * sectors;
    g.inertia += 0.25 * ra2 * ra2 * sectors;
}

#[cfg(test)]
pub(crate) mod tests;
