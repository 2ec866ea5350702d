//! # Piecewise-linear finite elements (Galerkin) in 1D and 2D
//!
//! Document §4.2 (eqs. 4.1, 4.2) and §5.3; docs/definitions.md §3 item 1. The basis function `s_a` is
//! the hat function of node `a`: linear on every element (segment in 1D, triangle in
//! 2D), 1 at `a` and 0 at every other node.
//!
//! ## Matrices
//!
//! * **Stiffness** `Λ_ab = −∫ ∇s_a·∇s_b`. Per element `e` of measure `|e|` the
//!   gradients are constant, so `Λ_ab = −Σ_e |e| ∇s_a·∇s_b`.
//!   - 1D (§4.2.2): an element of length `h` adds `+1/h` off the diagonal and `−1/h` on
//!     it. Nodes may come in any order; they are sorted internally.
//!   - 2D (§4.2.3, eq. 4.2, the cotangent formula): `Λ_ab = ½ (cot θ_ab + cot θ'_ab)`
//!     for an edge `a–b`, where `θ, θ'` are the angles opposite the edge in its one or
//!     two triangles, and `Λ_aa = −Σ_{b≠a} Λ_ab` (zero row sums, "consistency of order
//!     zero" in the document). It equals `−A ∇s_a·∇s_b` per triangle, which the tests
//!     check.
//! * **Consistent mass** `m_ab = ∫ s_a s_b = Σ_e |e| (1 + δ_ab) / ((d+1)(d+2))`:
//!   1D `h/3` diagonal and `h/6` off it; 2D `A/6` and `A/12` per triangle.
//! * **Lumped mass** `m_a = Σ_b m_ab = ∫ s_a = Σ_{e∋a} |e| / (d+1)` (`h/2`, `A/3`); the
//!   lumped masses sum to the measure of the meshed domain.
//! * **Gradient matrices** `G_ab = ∫ s_a ∇s_b = Σ_e |e|/(d+1) ∇s_b|_e` (§5.3.3), one
//!   sparse matrix per Cartesian component.
//!
//! ## Operators
//!
//! * **Lumped Laplacian** (`fem-lumped`, §5.3.1): `g = m₀⁻¹ Λ f`, a [`Csr`].
//!   In 1D row `a` is `2/(h₋+h₊) [f₊/h₊ + f₋/h₋ − (1/h₋ + 1/h₊) f_a]`, which is exact on
//!   every quadratic for any node set (`Λ x² = h₋ + h₊ = 2 m_a`).
//! * **Full Laplacian** (`fem-full`): `g = m⁻¹ Λ f`, see [`FullLaplacian`] for the
//!   factorised mass matrix and [`MassBoundaryRule`] for the treatment of boundary rows
//!   (default: the unknown `g` on Dirichlet nodes is extrapolated linearly from the
//!   interior, which keeps the 1D operator exact on cubics for any node set).
//! * **Gradient**: `(∇f)_a = (1/m_a) Σ_b G_ab f_b = (1/m_a) ∫ s_a ∇(Σ_b s_b f_b)`. It is
//!   exact for linear `f` at every node, because then `∇f` is constant and `∫ s_a = m_a`.
//! * **Divergence**, from the generic formulation of §4.3.1: there the divergence
//!   `(∇·v)_a = (1/V_a) Σ_b dV_a/dR_b · v_b` (eq. 4.7) and the gradient
//!   `(∇p)_a = −(1/V_a) Σ_b dV_b/dR_a p_b` (eq. 4.15) use the same vectors with the
//!   indices swapped and a sign change, which makes them adjoint. With `V_a = m_a` and
//!   the gradient `m₀⁻¹ G` above, the matching divergence is
//!   `D_i = −m₀⁻¹ G_iᵀ`, i.e. `(∇·v)_a = −(1/m_a) Σ_b ∫ s_b ∇s_a · v_b
//!   = −(1/m_a) ∫ ∇s_a · v_h`. That is what [`Mesh::divergence`] returns. The adjointness
//!   `Σ_a m_a p_a (∇·v)_a = −Σ_a m_a v_a·(∇p)_a` holds exactly. Integrating by parts,
//!   `−∫ ∇s_a·v_h = ∫ s_a ∇·v_h − ∮ s_a v_h·n`, so on interior nodes (where `s_a` vanishes on
//!   the boundary) `D` coincides with the "direct" form `m₀⁻¹ G·v`; the two differ only in
//!   boundary rows, which carry the boundary flux.
//! * **div∘grad** (`fem-divgrad`): `Σ_i D_i (m₀⁻¹ G_i) = −m₀⁻¹ Σ_i G_iᵀ m₀⁻¹ G_i`, a
//!   symmetric negative semi-definite matrix scaled by `m₀⁻¹` (computed with
//!   [`Csr::sum_of_products`]). The gradient inside is evaluated at every node, boundary nodes
//!   included (their rows are consistent), and only the output rows of boundary nodes
//!   are cleared.
//! * **Poisson (inverse) problem**: see [`Mesh::poisson`].
//!
//! ## Boundary nodes
//!
//! A `boundary` mask marks Dirichlet nodes (the ring of docs/definitions.md §4): they carry known values
//! and take part as neighbours, but nothing is evaluated on them — their rows of every
//! operator are empty (zero). The rows of boundary nodes in `Λ` miss the boundary term of
//! Gauss' theorem, so they are not a Laplacian. Without a mask every row is kept.
//!
//! ## Mesh input
//!
//! 2D: points and counter-clockwise triangles (indices into the points), e.g. a Delaunay
//! triangulation. Triangles with zero or negative signed area (exact orientation test)
//! are rejected. A node in no element has no basis function support: its rows are
//! undefined and it must be marked as boundary (or removed).
//!
//! Periodic domains: [`Mesh::from_nodes_1d_periodic`] adds the element that closes the
//! loop; [`Mesh::from_periodic_triangles`] takes triangles whose vertices are images of
//! the nodes in neighbouring cells (integer offsets times the period, the usual
//! representation of periodic triangulations). Geometry uses the image positions; rows
//! and columns are the nodes. On the torus there is no boundary: `Λ` has zero row and
//! column sums and the divergence equals the direct form `m₀⁻¹ G·v` on every row.

use std::borrow::Cow;

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::geometry::delaunay::predicates::{orient2d, orient2d_value};
use crate::geometry::delaunay::Triangulation;
use crate::geometry::frame::Frame;
use crate::geometry::voronoi::Rect;
use crate::linalg::sparse::{Csr, RowPieces, StackRow};
use crate::particles::relabel::Relabel;
use crate::particles::ParticleSet;

mod periodic;
mod solve;
#[cfg(test)]
mod tests;

pub use periodic::{periodic_triangles, PeriodicTriangles};
pub use solve::{FullLaplacian, MassBoundaryRule, MassKind, MassSolver, ITERATIVE_MIN};

/// Distinct columns merged on the stack per assembled row (a Delaunay vertex has ~6).
const ROW_BUF: usize = 32;

/// A mesh of linear simplices (segments in 1D, triangles in 2D) with the per-element
/// data every FEM matrix needs: measure, constant basis gradients and (2D) the
/// cotangents of the angles.
///
/// ```
/// use _core::operators::fem::Mesh;
/// // Three nodes in any order on [0, 1].
/// let mesh = Mesh::from_nodes_1d(&[1.0, 0.0, 0.25]).unwrap();
/// let m0 = mesh.lumped_mass();
/// assert!((m0.iter().sum::<f64>() - 1.0).abs() < 1e-15);
/// ```
#[derive(Debug, Clone)]
pub struct Mesh {
    n: usize,
    dim: usize,
    /// Node coordinates (1D: `[x, 0]`).
    coords: Vec<[f64; 2]>,
    /// Vertex indices; 1D elements use the first two slots.
    elements: Vec<[usize; 3]>,
    /// Length (1D) or area (2D).
    measure: Vec<f64>,
    /// Gradient of each local basis function (1D: x component only).
    grads: Vec<[[f64; 2]; 3]>,
    /// 2D: cotangent of the angle at each local vertex.
    cot: Vec<[f64; 3]>,
    /// Vertex → (element, local index) map in CSR form: `slots[ptr[a]..ptr[a+1]]`
    /// holds `3 e + local`.
    vert_ptr: Vec<usize>,
    vert_slots: Vec<usize>,
    /// Node labels along the Hilbert curve ([`Mesh::delaunay`]): the fields above use
    /// internal labels, every public method takes and returns user labels.
    relabel: Option<Relabel>,
}

/// Relative shear `x += ε (y − y_min)` of the coordinates given to the triangulator by
/// [`delaunay_triangles`] (the FEM geometry itself is not sheared).
pub const TIE_BREAK_SHEAR: f64 = 1e-7;

/// Counter-clockwise Delaunay triangles of `points` for a FEM mesh, in the points'
/// labels.
///
/// Ties: on a regular grid every cell is cocircular and either diagonal is Delaunay. An
/// arbitrary mix of diagonals makes the lumped mass `m_a = (#triangles at a)·h²/6`
/// fluctuate by up to ±33 %, and the 2D FEM Laplacian then does not converge even on the
/// regular layout (layouts built from `k/(L+1)` are not exactly cocircular after rounding,
/// so the exact triangulation alone cuts them either way). The points are therefore
/// triangulated after the shear [`TIE_BREAK_SHEAR`] (an affine map, so a periodic set
/// stays periodic), which turns every grid cell into a parallelogram with a unique,
/// shorter diagonal: all cells are cut the same way and the regular layout gives the
/// five-point stencil. Configurations that are not within ~1e-7 of a tie are unaffected.
/// The triangles are re-oriented counter-clockwise for the unsheared points by the exact
/// orientation test; a triangle that the shear flattens is dropped (none is, for points
/// that are not within ~1e-7 of collinear).
///
/// # Errors
/// As [`Triangulation::new`] (too few, non-finite, collinear or duplicate points).
pub fn delaunay_triangles(points: &[[f64; 2]]) -> Result<Vec<[usize; 3]>> {
    let (order, _, triangles) = delaunay_along_curve(points)?;
    Ok(triangles
        .into_par_iter()
        .map(|t| t.map(|k| order[k] as usize))
        .collect())
}

/// [`delaunay_triangles`] in curve labels: the Hilbert order of the (sheared) points, the
/// points in that order, and the triangles on those labels.
type AlongCurve = (Vec<u32>, Vec<[f64; 2]>, Vec<[usize; 3]>);

/// See [`AlongCurve`].
fn delaunay_along_curve(points: &[[f64; 2]]) -> Result<AlongCurve> {
    crate::error::check_finite(points)?;
    // every orientation below is taken in the exact power-of-two frame: on the raw
    // coordinates the products of the predicate underflow at tiny scales (around 1e-160
    // and below), and points that are not collinear would test as collinear
    let frame = Frame::for_predicates(points, &[], "points")?;
    // collinear input: the same error as the triangulation's (the shear below could round
    // a line into a sliver of flattened triangles, which the re-orientation then drops)
    if let Some(&p0) = points.first() {
        if let Some(&p1) = points.iter().find(|&&p| p != p0) {
            let c = |p: [f64; 2]| {
                let q = frame.point(p);
                robust::Coord { x: q[0], y: q[1] }
            };
            if points
                .iter()
                .all(|&p| robust::orient2d(c(p0), c(p1), c(p)) == 0.0)
            {
                let mut distinct = points.to_vec();
                distinct.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
                distinct.dedup();
                return Err(Error::Collinear { n: distinct.len() });
            }
        }
    }
    let ymin = points.iter().map(|p| p[1]).fold(f64::INFINITY, f64::min);
    let sheared: Vec<[f64; 2]> = points
        .par_iter()
        .map(|p| [p[0] + TIE_BREAK_SHEAR * (p[1] - ymin), p[1]])
        .collect();
    let (order, triangles) = Triangulation::along_curve(&sheared)?;
    drop(sheared);
    let inner: Vec<[f64; 2]> = order.par_iter().map(|&i| points[i as usize]).collect();
    // exact orientation in the exact frame (no underflow at any scale)
    let c = |v: usize| frame.point(inner[v]);
    let triangles = triangles
        .into_par_iter()
        .filter_map(|t| {
            let o = orient2d(c(t[0]), c(t[1]), c(t[2]));
            if o > 0.0 {
                Some(t)
            } else if o < 0.0 {
                Some([t[0], t[2], t[1]])
            } else {
                None
            }
        })
        .collect();
    Ok((order, inner, triangles))
}

/// Index range, distinct vertices and positive orientation (exact predicate) of triangle
/// `t` with vertex positions `p` (in the mesh's exact frame).
fn check_triangle(n: usize, t: usize, tri: &[usize; 3], p: [[f64; 2]; 3]) -> Result<()> {
    if let Some(&v) = tri.iter().find(|&&v| v >= n) {
        return Err(Error::InvalidInput(format!(
            "triangle {t} refers to vertex {v}, but there are only {n} points"
        )));
    }
    if tri[0] == tri[1] || tri[1] == tri[2] || tri[0] == tri[2] {
        return Err(Error::InvalidInput(format!(
            "triangle {t} repeats a vertex: {tri:?} (in a periodic mesh: the period is too \
             small for the triangle)"
        )));
    }
    if orient2d(p[0], p[1], p[2]) <= 0.0 {
        return Err(Error::InvalidInput(format!(
            "triangle {t} {tri:?} is degenerate or clockwise; triangles must be \
             counter-clockwise with positive area"
        )));
    }
    Ok(())
}

/// Area, basis gradients and angle cotangents of a (valid, CCW) triangle with vertex
/// positions `p` in `frame` (see [`crate::geometry::frame`]), in input units.
///
/// Twice the area is the accurate orientation value ([`orient2d_value`]): on a sliver
/// (three nearly collinear vertices, e.g. a rotated boundary ring) the float formula
/// cancels to 0 or to the wrong magnitude, which made `∇s = perp(d)/(2A)` infinite and
/// `|e| ∇s` NaN. The quantities are computed at unit scale and mapped back exactly (areas
/// by `2^-2k`, gradients by `2^k`).
///
/// # Errors
/// [`Error::InvalidInput`] naming triangle `t` when its area or gradients leave the
/// normal floating-point range in input units.
fn triangle_data(
    t: usize,
    tri: &[usize; 3],
    p: [[f64; 2]; 3],
    frame: Frame,
) -> Result<(f64, [[f64; 2]; 3], [f64; 3])> {
    let e = |i: usize, j: usize| [p[j][0] - p[i][0], p[j][1] - p[i][1]];
    let twice_area = orient2d_value(p[0], p[1], p[2]);
    let mut g = [[0.0; 2]; 3];
    let mut ct = [0.0; 3];
    for k in 0..3 {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        // ∇s_k = perp(p_j − p_i) / (2A), perp(d) = (−d_y, d_x) (inward normal).
        let d = e(i, j);
        g[k] = [-d[1] / twice_area, d[0] / twice_area];
        // Angle at k between the edges to i and j: cot = (u·v) / |u × v|.
        let (u, v) = (e(k, i), e(k, j));
        ct[k] = (u[0] * v[0] + u[1] * v[1]) / twice_area;
    }
    let area = frame.area(0.5 * twice_area);
    let g = g.map(|gk| gk.map(|x| frame.to_frame(x)));
    let finite = g.iter().flatten().chain(&ct).all(|x| x.is_finite());
    if !(area.is_finite() && area >= f64::MIN_POSITIVE && finite) {
        return Err(Error::InvalidInput(format!(
            "triangle {t} {tri:?} has area {area:e}: its FEM data (area, basis gradients, \
             cotangents) leave the range of normal double-precision numbers; the points \
             are too close together or too far apart (rescale them)"
        )));
    }
    Ok((area, g, ct))
}

/// Periodic images of the vertices: `offsets[t][k]` times the period is added to the
/// position of vertex `k` of triangle `t`.
type Images<'a> = Option<(&'a [[[i32; 2]; 3]], [f64; 2])>;

impl Mesh {
    /// A 1D mesh on the nodes `x` (any order): the elements join consecutive nodes in
    /// sorted order. Needs at least two distinct nodes; identical coordinates are
    /// rejected with [`Error::Duplicate`].
    pub fn from_nodes_1d(x: &[f64]) -> Result<Self> {
        Self::nodes_1d(x, None)
    }

    /// A periodic 1D mesh: as [`Mesh::from_nodes_1d`] plus the element that closes the
    /// loop from the last node to the first, of length `period − (x_max − x_min)`. The
    /// nodes must span less than one period.
    pub fn from_nodes_1d_periodic(x: &[f64], period: f64) -> Result<Self> {
        if !(period.is_finite() && period > 0.0) {
            return Err(Error::InvalidInput(format!(
                "the period must be finite and positive, got {period}"
            )));
        }
        Self::nodes_1d(x, Some(period))
    }

    fn nodes_1d(x: &[f64], period: Option<f64>) -> Result<Self> {
        let n = x.len();
        if n < 2 {
            return Err(Error::TooFewPoints {
                what: "a 1D FEM mesh",
                n,
                need: 2,
            });
        }
        if let Some(index) = x.iter().position(|v| !v.is_finite()) {
            return Err(Error::NonFinite { index });
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| x[a].total_cmp(&x[b]).then(a.cmp(&b)));
        let mut elements = Vec::with_capacity(n);
        let mut measure = Vec::with_capacity(n);
        let mut grads = Vec::with_capacity(n);
        let mut push = |a: usize, b: usize, h: f64| {
            elements.push([a, b, usize::MAX]);
            measure.push(h);
            grads.push([[-1.0 / h, 0.0], [1.0 / h, 0.0], [0.0, 0.0]]);
        };
        for w in order.windows(2) {
            let (a, b) = (w[0], w[1]);
            let h = x[b] - x[a];
            if h <= 0.0 {
                return Err(Error::Duplicate {
                    first: a.min(b),
                    second: a.max(b),
                });
            }
            push(a, b, h);
        }
        if let Some(period) = period {
            let (first, last) = (order[0], order[n - 1]);
            let h = period - (x[last] - x[first]);
            if h <= 0.0 {
                return Err(Error::InvalidInput(format!(
                    "the nodes span {} but the period is {period}; they must lie within one \
                     period",
                    x[last] - x[first]
                )));
            }
            push(last, first, h);
        }
        let coords = x.iter().map(|&v| [v, 0.0]).collect();
        Ok(Self::with_vertex_map(
            n,
            1,
            coords,
            elements,
            measure,
            grads,
            Vec::new(),
        ))
    }

    /// The mesh of a 1D particle set: elements between consecutive nodes, plus the element
    /// closing the loop if the set's domain is periodic (a closed domain box is not used:
    /// the mesh covers the nodes' hull).
    ///
    /// # Errors
    /// As [`Mesh::from_nodes_1d`] and [`Mesh::from_nodes_1d_periodic`].
    pub fn from_particles_1d(set: &ParticleSet<1>) -> Result<Self> {
        let x: Vec<f64> = set.points().iter().map(|p| p[0]).collect();
        match set.domain() {
            Some(d) if d.periodic[0] => Self::from_nodes_1d_periodic(&x, d.size(0)),
            _ => Self::from_nodes_1d(&x),
        }
    }

    /// The mesh of a 2D particle set: [`Mesh::delaunay`] of its points, or, if the set's
    /// domain is periodic, the periodic triangulation of [`periodic_triangles`] on the
    /// torus. A closed domain box is not used (the mesh covers the points' convex hull;
    /// the box closes Voronoi cells, not elements).
    ///
    /// # Errors
    /// As [`Mesh::delaunay`] and [`periodic_triangles`]; [`Error::InvalidInput`] for a
    /// domain periodic on one axis only.
    pub fn from_particles(set: &ParticleSet<2>) -> Result<Self> {
        match set.domain().map(|d| (d, d.periodic)) {
            Some((d, [true, true])) => {
                let rect = Rect::new(d.lo[0], d.lo[1], d.hi[0], d.hi[1]);
                let pt = periodic_triangles(set.points(), rect)?;
                Self::from_periodic_triangles(
                    set.points(),
                    &pt.triangles,
                    &pt.offsets,
                    [d.size(0), d.size(1)],
                )
            }
            Some((_, [true, false] | [false, true])) => Err(Error::InvalidInput(
                "FEM meshes of a domain periodic on one axis only are not implemented".into(),
            )),
            _ => Self::delaunay(set.points()),
        }
    }

    /// A 2D mesh from `points` and counter-clockwise `triangles`.
    pub fn from_triangles(points: &[[f64; 2]], triangles: &[[usize; 3]]) -> Result<Self> {
        Self::triangles_2d(Cow::Borrowed(points), Cow::Borrowed(triangles), None, true)
    }

    /// A 2D mesh of the Delaunay triangulation of `points` ([`delaunay_triangles`]),
    /// stored with node labels along the Hilbert curve so that assembly reads neighbouring
    /// data from neighbouring memory (see [`crate::particles::relabel`]); inputs and outputs are in
    /// the labels of `points`, as for every mesh.
    ///
    /// # Errors
    /// As [`delaunay_triangles`].
    pub fn delaunay(points: &[[f64; 2]]) -> Result<Self> {
        let (order, inner, triangles) = delaunay_along_curve(points)?;
        let mut mesh = Self::triangles_2d(Cow::Owned(inner), Cow::Owned(triangles), None, false)?;
        mesh.relabel = Some(Relabel::from_order(
            order.into_iter().map(|i| i as usize).collect(),
        ));
        Ok(mesh)
    }

    /// A periodic 2D mesh on the torus of size `period`: vertex `k` of triangle `t` sits
    /// at `points[triangles[t][k]] + offsets[t][k] · period` (componentwise), the image of
    /// the node in the neighbouring cell (the representation of periodic triangulations
    /// with integer offsets). Geometry uses the image positions; the nodes, and so the
    /// matrix rows and columns, are the `points`.
    pub fn from_periodic_triangles(
        points: &[[f64; 2]],
        triangles: &[[usize; 3]],
        offsets: &[[[i32; 2]; 3]],
        period: [f64; 2],
    ) -> Result<Self> {
        if offsets.len() != triangles.len() {
            return Err(Error::InvalidInput(format!(
                "offsets has {} entries for {} triangles",
                offsets.len(),
                triangles.len()
            )));
        }
        if !period.iter().all(|p| p.is_finite() && *p > 0.0) {
            return Err(Error::InvalidInput(format!(
                "the period must be finite and positive, got {period:?}"
            )));
        }
        Self::triangles_2d(
            Cow::Borrowed(points),
            Cow::Borrowed(triangles),
            Some((offsets, period)),
            true,
        )
    }

    /// `check`: validate the triangles (off only for [`delaunay_triangles`]' own output).
    fn triangles_2d(
        points: Cow<'_, [[f64; 2]]>,
        triangles: Cow<'_, [[usize; 3]]>,
        images: Images<'_>,
        check: bool,
    ) -> Result<Self> {
        let n = points.len();
        if n < 3 {
            return Err(Error::TooFewPoints {
                what: "a 2D FEM mesh",
                n,
                need: 3,
            });
        }
        crate::error::check_finite(&points)?;
        if triangles.is_empty() {
            return Err(Error::InvalidInput(
                "a 2D FEM mesh needs at least one triangle".into(),
            ));
        }
        // the exact frame of every vertex position (images included: bounded by the
        // largest coordinate plus the largest shift)
        let extra = match images {
            Some((off, per)) => {
                let big = |k: usize| {
                    let shift = off
                        .iter()
                        .flatten()
                        .map(|o| f64::from(o[k]).abs())
                        .fold(0.0, f64::max);
                    points.iter().map(|p| p[k].abs()).fold(0.0, f64::max) + shift * per[k]
                };
                vec![big(0), big(1)]
            }
            None => Vec::new(),
        };
        let frame = Frame::for_predicates(&points, &extra, "points")?;
        let position = |t: usize, tri: &[usize; 3]| -> [[f64; 2]; 3] {
            let mut p = [[0.0; 2]; 3];
            for k in 0..3 {
                // Out-of-range indices are reported by `check_triangle`; use a dummy here.
                let q = points.get(tri[k]).copied().unwrap_or([0.0, 0.0]);
                p[k] = frame.point(match images {
                    Some((off, per)) => [
                        q[0] + f64::from(off[t][k][0]) * per[0],
                        q[1] + f64::from(off[t][k][1]) * per[1],
                    ],
                    None => q,
                });
            }
            p
        };
        // Validate in parallel, reporting the first bad triangle; then compute the
        // per-triangle data in parallel.
        if check {
            if let Some(err) = triangles
                .par_iter()
                .enumerate()
                .find_map_first(|(t, tri)| check_triangle(n, t, tri, position(t, tri)).err())
            {
                return Err(err);
            }
        }
        let m = triangles.len();
        let mut measure = vec![0.0; m];
        let mut grads = vec![[[0.0; 2]; 3]; m];
        let mut cot = vec![[0.0; 3]; m];
        if let Some(err) = measure
            .par_iter_mut()
            .zip(grads.par_iter_mut())
            .zip(cot.par_iter_mut())
            .zip(triangles.par_iter())
            .enumerate()
            .map(|(t, (((ms, g), c), tri))| {
                (*ms, *g, *c) = triangle_data(t, tri, position(t, tri), frame)?;
                Ok(())
            })
            .find_map_first(|r: Result<()>| r.err())
        {
            return Err(err);
        }
        Ok(Self::with_vertex_map(
            n,
            2,
            points.into_owned(),
            triangles.into_owned(),
            measure,
            grads,
            cot,
        ))
    }

    fn with_vertex_map(
        n: usize,
        dim: usize,
        coords: Vec<[f64; 2]>,
        elements: Vec<[usize; 3]>,
        measure: Vec<f64>,
        grads: Vec<[[f64; 2]; 3]>,
        cot: Vec<[f64; 3]>,
    ) -> Self {
        let k = dim + 1;
        let mut vert_ptr = vec![0usize; n + 1];
        for el in &elements {
            for &v in &el[..k] {
                vert_ptr[v + 1] += 1;
            }
        }
        for i in 0..n {
            vert_ptr[i + 1] += vert_ptr[i];
        }
        let mut next = vert_ptr.clone();
        let mut vert_slots = vec![0usize; vert_ptr[n]];
        for (e, el) in elements.iter().enumerate() {
            for (l, &v) in el[..k].iter().enumerate() {
                vert_slots[next[v]] = 3 * e + l;
                next[v] += 1;
            }
        }
        Self {
            n,
            dim,
            coords,
            elements,
            measure,
            grads,
            cot,
            vert_ptr,
            vert_slots,
            relabel: None,
        }
    }

    /// Internal label of user node `u`.
    #[inline]
    fn internal(&self, u: usize) -> usize {
        self.relabel.as_ref().map_or(u, |r| r.internal(u))
    }

    /// User label of internal node `i`.
    #[inline]
    fn user(&self, i: usize) -> usize {
        self.relabel.as_ref().map_or(i, |r| r.user(i))
    }

    /// An assembled matrix in user labels.
    fn to_user(&self, a: Csr) -> Csr {
        match &self.relabel {
            Some(r) => r.csr_to_user(&a),
            None => a,
        }
    }

    /// A checked user-labelled boundary mask in internal labels.
    fn mask_in<'a>(&self, boundary: Option<&'a [bool]>) -> Result<Option<Cow<'a, [bool]>>> {
        self.check_mask(boundary)?;
        Ok(boundary.map(|b| match &self.relabel {
            Some(r) => Cow::Owned(r.gather(b)),
            None => Cow::Borrowed(b),
        }))
    }

    /// Number of nodes.
    #[must_use]
    pub fn num_nodes(&self) -> usize {
        self.n
    }

    /// Spatial dimension (1 or 2).
    #[must_use]
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// Coordinates of node `a` (`d` components).
    #[must_use]
    pub fn node(&self, a: usize) -> &[f64] {
        &self.coords[self.internal(a)][..self.dim]
    }

    /// Number of elements.
    #[must_use]
    pub fn num_elements(&self) -> usize {
        self.elements.len()
    }

    /// Vertices of element `e` (two in 1D, three in 2D).
    #[must_use]
    pub fn element(&self, e: usize) -> Vec<usize> {
        self.elements[e][..=self.dim]
            .iter()
            .map(|&i| self.user(i))
            .collect()
    }

    /// Assemble a node-by-node matrix in parallel, in user labels: row `a` collects
    /// `value(e, local_a, local_b)` for every element `e ∋ a` and every vertex `b` of `e`.
    /// Rows with `skip[a]` (a mask in internal labels) are left empty.
    ///
    /// The rows are built in internal (spatially ordered) labels, where a row's data are
    /// neighbours in memory, and relabelled in one pass; that is faster than building
    /// them in user order, which would read each node's star from a random place.
    fn assemble<F>(&self, skip: Option<&[bool]>, value: F) -> Csr
    where
        F: Fn(usize, usize, usize) -> f64 + Sync,
    {
        self.assemble_rows(skip, true, value)
    }

    /// [`Mesh::assemble`] in user (`user_labels`) or internal labels.
    fn assemble_rows<F>(&self, skip: Option<&[bool]>, user_labels: bool, value: F) -> Csr
    where
        F: Fn(usize, usize, usize) -> f64 + Sync,
    {
        let rows = self.rows_in(skip, value);
        match &self.relabel {
            // relabelled straight from the pieces the rows were built in (and sorted there)
            Some(r) if user_labels => r.rows_to_user(|i| rows.row(i), None),
            _ => rows.into_csr(self.n),
        }
    }

    /// [`Mesh::assemble`] in internal labels (rows and columns).
    fn assemble_in<F>(&self, skip: Option<&[bool]>, value: F) -> Csr
    where
        F: Fn(usize, usize, usize) -> f64 + Sync,
    {
        self.rows_in(skip, value).into_csr(self.n)
    }

    /// The rows of [`Mesh::assemble`] in internal labels, columns merged but unsorted, in
    /// the pieces they are computed in.
    fn rows_in<F>(&self, skip: Option<&[bool]>, value: F) -> RowPieces
    where
        F: Fn(usize, usize, usize) -> f64 + Sync,
    {
        let k = self.dim + 1;
        // a node of a conforming mesh has at most (incident elements + 2) distinct columns
        let reserve = |lo: usize, hi: usize| self.vert_ptr[hi] - self.vert_ptr[lo] + 2 * (hi - lo);
        RowPieces::build(self.n, self.n, reserve, |a, spill, cols, vals| {
            if skip.is_some_and(|s| s[a]) {
                return;
            }
            // duplicate columns merged on the stack (a node has few neighbours)
            let mut acc = StackRow::<ROW_BUF>::default();
            for &slot in &self.vert_slots[self.vert_ptr[a]..self.vert_ptr[a + 1]] {
                let (e, la) = (slot / 3, slot % 3);
                for lb in 0..k {
                    acc.add(self.elements[e][lb], value(e, la, lb), spill);
                }
            }
            acc.finish_into(spill, cols, vals);
        })
    }

    /// Local stiffness `−|e| ∇s_a·∇s_b` (1D) or its cotangent form (2D, eq. 4.2).
    #[inline]
    fn local_stiffness(&self, e: usize, la: usize, lb: usize) -> f64 {
        if self.dim == 1 {
            let h = self.measure[e];
            if la == lb {
                -1.0 / h
            } else {
                1.0 / h
            }
        } else if la == lb {
            // −½ (cot at the two other vertices): minus the off-diagonal row sum.
            -0.5 * (self.cot[e][(la + 1) % 3] + self.cot[e][(la + 2) % 3])
        } else {
            0.5 * self.cot[e][3 - la - lb]
        }
    }

    /// Stiffness matrix `Λ_ab = −∫ ∇s_a·∇s_b` (symmetric, zero row sums, negative
    /// semi-definite), `n × n`.
    #[must_use]
    pub fn stiffness(&self) -> Csr {
        self.assemble(None, |e, la, lb| self.local_stiffness(e, la, lb))
    }

    /// Consistent mass matrix `m_ab = ∫ s_a s_b` (symmetric positive semi-definite;
    /// definite when every node belongs to an element), `n × n`.
    #[must_use]
    pub fn mass(&self) -> Csr {
        let den = ((self.dim + 1) * (self.dim + 2)) as f64;
        self.assemble(None, |e, la, lb| {
            self.measure[e] * if la == lb { 2.0 } else { 1.0 } / den
        })
    }

    /// Lumped mass `m_a = Σ_b m_ab = ∫ s_a`, length `n`.
    #[must_use]
    pub fn lumped_mass(&self) -> Vec<f64> {
        let m0 = self.lumped_mass_in();
        match &self.relabel {
            Some(r) => r.scatter(&m0),
            None => m0,
        }
    }

    /// [`Mesh::lumped_mass`] in internal labels.
    fn lumped_mass_in(&self) -> Vec<f64> {
        let den = (self.dim + 1) as f64;
        (0..self.n)
            .into_par_iter()
            .map(|a| {
                self.vert_slots[self.vert_ptr[a]..self.vert_ptr[a + 1]]
                    .iter()
                    .map(|&s| self.measure[s / 3])
                    .sum::<f64>()
                    / den
            })
            .collect()
    }

    /// Gradient matrices `G_ab = ∫ s_a ∂_i s_b`, one per component `i < d`.
    #[must_use]
    pub fn gradient_matrices(&self) -> Vec<Csr> {
        let den = (self.dim + 1) as f64;
        (0..self.dim)
            .map(|i| {
                self.assemble(None, |e, _la, lb| {
                    self.measure[e] / den * self.grads[e][lb][i]
                })
            })
            .collect()
    }

    /// `1/m_a` for every node in an element (0 for a boundary node in none), with the
    /// boundary mask and the result in internal labels; a non-boundary node in no element
    /// is an error.
    fn inverse_lumped_mass(&self, boundary: Option<&[bool]>) -> Result<Vec<f64>> {
        let m0 = self.lumped_mass_in();
        let mut inv = vec![0.0; self.n];
        for a in 0..self.n {
            if m0[a] > 0.0 {
                inv[a] = 1.0 / m0[a];
            } else if !boundary.is_some_and(|b| b[a]) {
                return Err(Error::InvalidInput(format!(
                    "node {} belongs to no element, so its FEM rows are undefined; remove it \
                     or mark it as a boundary node",
                    self.user(a)
                )));
            }
        }
        Ok(inv)
    }

    pub(crate) fn check_mask(&self, boundary: Option<&[bool]>) -> Result<()> {
        match boundary {
            Some(b) if b.len() != self.n => Err(Error::InvalidInput(format!(
                "boundary mask has length {}, expected one entry per node ({})",
                b.len(),
                self.n
            ))),
            _ => Ok(()),
        }
    }

    /// Lumped-mass Laplacian `g = m₀⁻¹ Λ f` (`fem-lumped`). Rows of `boundary` nodes are
    /// empty.
    pub fn laplacian_lumped(&self, boundary: Option<&[bool]>) -> Result<Csr> {
        let b = self.mask_in(boundary)?;
        let b = b.as_deref();
        let inv = self.inverse_lumped_mass(b)?;
        finite_rows(
            self.assemble(b, |e, la, lb| {
                inv[self.elements[e][la]] * self.local_stiffness(e, la, lb)
            }),
            "fem-lumped Laplacian",
        )
    }

    /// Gradient operators `(∇f)_a = (1/m_a) Σ_b G_ab f_b`, one [`Csr`] per component.
    /// Rows of `boundary` nodes are empty.
    pub fn gradient(&self, boundary: Option<&[bool]>) -> Result<Vec<Csr>> {
        let b = self.mask_in(boundary)?;
        let b = b.as_deref();
        let inv = self.inverse_lumped_mass(b)?;
        let den = (self.dim + 1) as f64;
        (0..self.dim)
            .map(|i| {
                finite_rows(
                    self.assemble(b, |e, la, lb| {
                        inv[self.elements[e][la]] * self.measure[e] / den * self.grads[e][lb][i]
                    }),
                    "FEM gradient",
                )
            })
            .collect()
    }

    /// Divergence operators `D_i = −m₀⁻¹ G_iᵀ` (the adjoint of [`Mesh::gradient`], §4.3.1):
    /// `(∇·v)_a = Σ_i (D_i v_i)_a`. Rows of `boundary` nodes are empty.
    pub fn divergence(&self, boundary: Option<&[bool]>) -> Result<Vec<Csr>> {
        let b = self.mask_in(boundary)?;
        self.divergence_rows(b.as_deref(), true)?
            .into_iter()
            .map(|d| finite_rows(d, "FEM divergence"))
            .collect()
    }

    /// [`Mesh::divergence`] with the mask in internal labels and the result in user
    /// (`user_labels`) or internal labels.
    fn divergence_rows(&self, boundary: Option<&[bool]>, user_labels: bool) -> Result<Vec<Csr>> {
        let inv = self.inverse_lumped_mass(boundary)?;
        let den = (self.dim + 1) as f64;
        // (G_iᵀ)_ab = G_ba = Σ_{e ∋ a, b} |e|/(d+1) ∂_i s_a|_e.
        Ok((0..self.dim)
            .map(|i| {
                self.assemble_rows(boundary, user_labels, |e, la, _lb| {
                    -inv[self.elements[e][la]] * self.measure[e] / den * self.grads[e][la][i]
                })
            })
            .collect())
    }

    /// The div∘grad Laplacian `Σ_i D_i (m₀⁻¹ G_i)` (`fem-divgrad`). The inner gradient is
    /// taken at every node; the rows of `boundary` nodes of the result are empty.
    pub fn divgrad(&self, boundary: Option<&[bool]>) -> Result<Csr> {
        let b = self.mask_in(boundary)?;
        let b = b.as_deref();
        let inv = self.inverse_lumped_mass(b)?;
        let den = (self.dim + 1) as f64;
        let grad: Vec<Csr> = (0..self.dim)
            .map(|i| {
                self.assemble_in(None, |e, la, lb| {
                    inv[self.elements[e][la]] * self.measure[e] / den * self.grads[e][lb][i]
                })
            })
            .collect();
        // the product in internal labels (neighbouring rows in neighbouring memory)
        let div = self.divergence_rows(b, false)?;
        let pairs: Vec<(&Csr, &Csr)> = div.iter().zip(&grad).collect();
        finite_rows(
            self.to_user(Csr::sum_of_products(&pairs)),
            "fem-divgrad Laplacian",
        )
    }
}

/// `m` itself if every entry is finite, else [`Error::InvalidInput`] naming the first row
/// (in `m`'s labels) with a non-finite entry: the triangles at that node are too flat for
/// double precision (their cotangents or inverse masses overflow).
fn finite_rows(m: Csr, what: &str) -> Result<Csr> {
    match m.data.par_iter().position_first(|v| !v.is_finite()) {
        None => Ok(m),
        Some(k) => {
            let row = m.indptr.partition_point(|&p| p <= k) - 1;
            Err(Error::InvalidInput(format!(
                "the {what} has a non-finite entry in row {row}: the triangles at node {row} \
                 are too flat (or too small) for double precision"
            )))
        }
    }
}
