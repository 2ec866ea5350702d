//! The per-step geometry of a Voronoi particle simulation (docs/definitions.md §5, document
//! §4.3.1, §5.1, §8.1): one call per time step updates the Delaunay triangulation of the
//! moving particles by flips, closes their Voronoi cells, and computes the volume
//! derivatives the pressure force needs and the FEM weights the viscous term needs, in
//! buffers that live across steps.
//!
//! # API
//!
//! ```
//! use _core::geometry::moving::{Boundary, VoronoiGeometry};
//! use _core::geometry::voronoi::Rect;
//! // a 10 x 10 block of water in a tank, free surface on top
//! let s = 0.1;
//! let mut x: Vec<[f64; 2]> = (0..100)
//!     .map(|k| [s * (0.5 + f64::from(k % 10)), s * (0.5 + f64::from(k / 10))])
//!     .collect();
//! let tank = Rect::new(0.0, 0.0, 4.0, 4.0);
//! let mut geo = VoronoiGeometry::new(vec![s; 100], 1.0, Boundary::Walls(tank)).unwrap();
//! let p = vec![1.0; 100];
//! let mut force = vec![[0.0; 2]; 100];
//! for _step in 0..3 {
//!     geo.update(&x).unwrap(); // flips (or a rebuild), cells, derivatives, FEM weights
//!     geo.pressure_force(&p, &mut force).unwrap(); // F_a = Σ_b p_b ∂V_b/∂r_a (eq. 4.14)
//!     for (xa, fa) in x.iter_mut().zip(&force) {
//!         xa[0] += 1e-4 * fa[0];
//!         xa[1] += 1e-4 * fa[1];
//!     }
//! }
//! let v: f64 = geo.areas().iter().sum();
//! assert!(v > 1.0 && v < 1.5); // the block plus the half-disk caps of its top row
//! ```
//!
//! * [`VoronoiGeometry::new`]`(h, eta, boundary)`: `h[a] > 0` the fixed length of particle
//!   `a` (e.g. the initial spacing), `eta` the disk factor (`R_a = eta·h[a]`; `f64::INFINITY`
//!   for no disk, allowed with walls or a periodic box), `boundary` one of [`Boundary`]:
//!   `Free` (disks only), `Walls(rect)` (disks ∩ the tank, the box closure of
//!   [`crate::geometry::voronoi`] when `eta` is infinite), `Periodic(rect)` (the periodic
//!   closure: ghost images, kept across steps and rebuilt only when the particles have
//!   moved too far for their margin).
//! * [`VoronoiGeometry::update`]`(&positions) -> Result<StepReport>`: every step. Flips
//!   when the motion allows, a fresh Bowyer–Watson build otherwise (the report says which).
//! * Per particle: [`VoronoiGeometry::areas`] `V_a`, [`VoronoiGeometry::free_surface`] (the
//!   cell has an arc), [`VoronoiGeometry::arc_vectors`] `∫_arcs n dl` (outward surface
//!   normal times length), [`VoronoiGeometry::wall_vectors`],
//!   [`VoronoiGeometry::moments`] (first and polar second moments of the cell), and
//!   [`VoronoiGeometry::lumped_mass`] (the FEM lumped mass `m_a = Σ_T |T|/3`).
//! * Volume derivatives, matrix-free: [`VoronoiGeometry::pressure_force`]
//!   `F_a = Σ_b p_b ∂V_b/∂r_a` (eq. 4.14) and [`VoronoiGeometry::volume_rate`]
//!   `dV_a/dt = Σ_b ∂V_a/∂r_b · v_b` (eq. 4.6); the raw rows through
//!   [`VoronoiGeometry::derivatives`]; as two CSR matrices in the shape of
//!   [`crate::geometry::voronoi::Dual::volume_gradient`] through
//!   [`VoronoiGeometry::volume_gradient`] (allocates; for tests and Python).
//! * The cells as polygons, for drawing: [`VoronoiGeometry::cell_polygons`] (the boundary
//!   of each closed cell as its area was integrated, disk arcs as chords of at most a given
//!   angle; [`CellPolygons`]).
//! * FEM lumped Laplacian on the current triangulation: [`VoronoiGeometry::laplacian`]
//!   `(L f)_a = (1/m_a) Σ_b Λ_ab (f_b − f_a)` for a vector field, with the cotangent weights
//!   `Λ_ab = ½(cot α + cot β)` of [`crate::operators::fem`] (eq. 4.2), raw through
//!   [`VoronoiGeometry::fem_weights`].
//!
//! Rows follow the particles' labels; row `a` lists the Delaunay neighbours of `a` in
//! counter-clockwise order from the one of smallest label (so a triangulation repaired by
//! flips and a fresh build of the same triangles give the same rows, bit for bit) (in the periodic closure a neighbour can appear more than once,
//! through different images, when the box holds few particles). Each row stores, per
//! neighbour `b`, `∂V_a/∂r_b` and `∂V_b/∂r_a` (both computed from `a`'s fan, see
//! [`crate::geometry::voronoi::free_surface`]), so every per-particle loop reads its own
//! row only, in a fixed order: results do not depend on the number of threads.
//!
//! # FEM mesh at a free surface
//!
//! The Delaunay triangulation of a fluid with a free surface spans its convex hull,
//! bridging gaps in the fluid. The FEM weights use only the triangles whose circumradius is
//! at most `min(R_a, R_b, R_c)` of their vertices (with `eta = ∞`, all of them): the
//! triangles whose Voronoi vertex lies in the closed cells — the alpha complex of the
//! disks, the dual of their union (Edelsbrunner 1995). A particle in no such triangle has
//! `m_a = 0` and a zero Laplacian row. The test is evaluated on the triangle's vertices in
//! a fixed order, so all three particles agree on it.
//!
//! # Cost and buffers
//!
//! After the first step nothing proportional to the number of particles is allocated
//! (the buffers are reused; rayon's task bookkeeping and a table of one slice per 1024
//! particles are the only allocations). Passes: the triangulation update (parallel tests,
//! sequential flips), one sequential vertex → triangle pass, then two parallel passes over
//! the particles (degrees, then the cells).

use rayon::prelude::*;

use crate::error::check_finite;
use crate::geometry::delaunay::kinetic::{
    KineticDelaunay, RebuildReason, Tri, UpdateReport, GHOST,
};
use crate::geometry::voronoi::free_surface::{closed_cell, CellScratch, FanEdge};
use crate::geometry::voronoi::periodic::INITIAL_MARGIN;
use crate::geometry::voronoi::{periodic_extension, Rect};
use crate::linalg::sparse::{split_at_bounds, Csr};
use crate::{Error, Result};

mod polygons;
pub use polygons::{CellPolygons, DEFAULT_CHORD_ANGLE};

/// Particles per parallel work item.
const CHUNK: usize = 1024;

/// How the cells are closed besides the disks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// Disks only (a free surface all around).
    Free,
    /// Disks and the walls of this tank (every particle must stay inside it).
    Walls(Rect),
    /// Periodic with this period rectangle (particles in `[x0, x1) × [y0, y1)`).
    Periodic(Rect),
}

/// What one [`VoronoiGeometry::update`] did.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StepReport {
    /// The triangulation update (flips, or the reason for a fresh build).
    pub triangulation: UpdateReport,
    /// Cells with an arc (free-surface particles).
    pub surface_cells: usize,
    /// Cells computed by polygon clipping (near a wall).
    pub polygon_cells: usize,
    /// Periodic closure: the ghost images were rebuilt this step (the first step, or the
    /// particles moved farther than the margin allowed).
    pub periodic_rebuild: bool,
}

/// The rows of the volume derivatives (see the module docs).
#[derive(Debug, Clone, Copy)]
pub struct Derivatives<'a> {
    /// Row `a` is `ptr[a]..ptr[a + 1]`.
    pub ptr: &'a [usize],
    /// The neighbour `b` of each entry.
    pub nbr: &'a [u32],
    /// `∂V_a/∂r_b`.
    pub dva_drb: &'a [[f64; 2]],
    /// `∂V_b/∂r_a`.
    pub dvb_dra: &'a [[f64; 2]],
    /// `∂V_a/∂r_a` per particle.
    pub diag: &'a [[f64; 2]],
}

/// The FEM lumped-Laplacian data on the current triangulation (same rows as
/// [`Derivatives`]).
#[derive(Debug, Clone, Copy)]
pub struct FemWeights<'a> {
    /// Row `a` is `ptr[a]..ptr[a + 1]`.
    pub ptr: &'a [usize],
    /// The neighbour `b` of each entry.
    pub nbr: &'a [u32],
    /// `Λ_ab = ½ (cot α + cot β)` over the FEM triangles of the edge (zero if none).
    pub weights: &'a [f64],
    /// Lumped mass `m_a = Σ_{T ∋ a} |T| / 3` over the FEM triangles.
    pub mass: &'a [f64],
}

/// Per work item: reusable buffers and what the item found.
#[derive(Debug, Default)]
struct Scratch {
    cell: CellScratch,
    ring: Vec<u32>,
    fan: Vec<FanEdge>,
    fem_tri: Vec<bool>,
    surface: usize,
    polygon: usize,
    /// Periodic: the largest reach of a circumdisk beyond the period rectangle.
    needed: f64,
    /// Smallest particle whose cell failed (unbounded, or a ghost in a periodic fan).
    failed: Option<usize>,
}

/// Ghost images of the periodic closure kept across steps.
#[derive(Debug, Clone, Default)]
struct Images {
    margin: f64,
    /// Extended vertex → particle, and its image shift in periods relative to the
    /// particle's position when the images were built.
    origin: Vec<u32>,
    shift: Vec<[i32; 2]>,
    /// Extended vertices of each particle (`list[ptr[i]..ptr[i + 1]]`).
    ptr: Vec<usize>,
    list: Vec<u32>,
    /// Per particle: periods crossed since the build, last position, position at build.
    wraps: Vec<[i32; 2]>,
    last: Vec<[f64; 2]>,
    start: Vec<[f64; 2]>,
    /// Largest displacement (per axis) of a particle since the build.
    moved: f64,
    /// Extended positions.
    ext: Vec<[f64; 2]>,
}

/// The geometry of a moving particle set, updated every step (see the module docs).
#[derive(Debug)]
pub struct VoronoiGeometry {
    n: usize,
    boundary: Boundary,
    eta: f64,
    /// `R_a²` (`+∞` without disks).
    r2: Vec<f64>,
    kin: Option<KineticDelaunay>,
    images: Images,
    /// Vertex of each particle in the triangulation.
    vertex: Vec<u32>,
    vslot: Vec<u32>,
    bounds: Vec<usize>,
    scratch: Vec<Scratch>,
    ptr: Vec<usize>,
    nbr: Vec<u32>,
    w_out: Vec<[f64; 2]>,
    w_in: Vec<[f64; 2]>,
    lap: Vec<f64>,
    areas: Vec<f64>,
    diag: Vec<[f64; 2]>,
    arc: Vec<[f64; 2]>,
    wall: Vec<[f64; 2]>,
    /// `(M_a, J_a)`: first and polar second moments of the cell about its particle.
    moments: Vec<([f64; 2], f64)>,
    surface: Vec<bool>,
    mass: Vec<f64>,
    ready: bool,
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
fn sub(a: [f64; 2], b: [f64; 2]) -> [f64; 2] {
    [a[0] - b[0], a[1] - b[1]]
}

#[inline]
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// The counter-clockwise ring of neighbours of vertex `v` from slot `start`.
fn ring_of(tris: &[Tri], v: u32, start: u32, ring: &mut Vec<u32>) -> bool {
    ring.clear();
    let mut t = start;
    for _ in 0..tris.len() {
        let tri = &tris[t as usize];
        let Some(i) = tri.v.iter().position(|&x| x == v) else {
            return false;
        };
        ring.push(tri.v[nx(i)]);
        t = tri.n[nx(i)];
        if t == start {
            return true;
        }
    }
    false
}

/// Rotate a vertex's `ring` to start at the neighbour of smallest (particle, vertex) label,
/// so the row (and every sum over it) does not depend on how the triangulation was stored
/// (flips or a fresh build).
fn canonical_start(ring: &mut [u32], origin: impl Fn(u32) -> usize) {
    if let Some(i0) = (0..ring.len())
        .filter(|&i| ring[i] != GHOST)
        .min_by_key(|&i| (origin(ring[i]), ring[i]))
    {
        ring.rotate_left(i0);
    }
}

/// The fan edge of the (non-ghost) neighbour `ring[i]` of the particle at `pa`, whose
/// disk has radius² `rb2`.
fn fan_edge(ring: &[u32], i: usize, pts: &[[f64; 2]], pa: [f64; 2], rb2: f64) -> FanEdge {
    let m = ring.len();
    let (b, l, r) = (ring[i], ring[(i + 1) % m], ring[(i + m - 1) % m]);
    let local = |u: u32| (u != GHOST).then(|| sub(pts[u as usize], pa));
    FanEdge {
        d: sub(pts[b as usize], pa),
        left: local(l),
        right: local(r),
        rb2,
    }
}

/// The walls relative to the particle at `pa`.
fn local_walls(walls: Option<Rect>, pa: [f64; 2]) -> Option<Rect> {
    walls.map(|w| Rect::new(w.x0 - pa[0], w.y0 - pa[1], w.x1 - pa[0], w.y1 - pa[1]))
}

/// Whether the triangle with these vertex ids and positions belongs to the FEM mesh: its
/// circumradius is at most `√r2min`. Evaluated in increasing id order, so every vertex of
/// the triangle gets the same answer.
fn fem_triangle(ids: [u32; 3], pos: [[f64; 2]; 3], r2min: f64) -> bool {
    if r2min == f64::INFINITY {
        return true;
    }
    let mut o = [0usize, 1, 2];
    o.sort_unstable_by_key(|&k| ids[k]);
    let (p0, p1, p2) = (pos[o[0]], pos[o[1]], pos[o[2]]);
    let (e0, e1, e2) = (sub(p1, p0), sub(p2, p1), sub(p0, p2));
    let l2 = |e: [f64; 2]| e[0] * e[0] + e[1] * e[1];
    let c = cross(e0, sub(p2, p0));
    // ρ² = l0² l1² l2² / (4 c²)
    l2(e0) * l2(e1) * l2(e2) <= 4.0 * c * c * r2min
}

/// `cot` of the angle at `c` in the triangle with the edge `a–b` (symmetric in `a`, `b`).
#[inline]
fn cot_at(pa: [f64; 2], pb: [f64; 2], pc: [f64; 2]) -> f64 {
    let (u, w) = (sub(pa, pc), sub(pb, pc));
    (u[0] * w[0] + u[1] * w[1]) / cross(u, w).abs()
}

impl VoronoiGeometry {
    /// The geometry of `h.len()` particles closed by disks of radius `eta · h[a]` and by
    /// `boundary` (see the module docs). Nothing is computed until the first
    /// [`VoronoiGeometry::update`].
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for fewer than 3 particles, a non-positive or non-finite
    /// `h[a]`, `eta` not positive (or NaN), an infinite `eta` with [`Boundary::Free`]
    /// (the hull cells would be unbounded), or a bad rectangle.
    pub fn new(h: Vec<f64>, eta: f64, boundary: Boundary) -> Result<Self> {
        let n = h.len();
        if n < 3 {
            return Err(Error::TooFewPoints {
                what: "Voronoi geometry",
                n,
                need: 3,
            });
        }
        if let Some(a) = h.iter().position(|&x| !(x.is_finite() && x > 0.0)) {
            return Err(Error::InvalidInput(format!(
                "h[{a}] = {} must be finite and positive",
                h[a]
            )));
        }
        if eta.is_nan() || eta <= 0.0 {
            return Err(Error::InvalidInput(format!(
                "eta (the disk radius in units of h) must be positive, got {eta}"
            )));
        }
        match boundary {
            Boundary::Free if eta == f64::INFINITY => {
                return Err(Error::InvalidInput(
                    "a free surface needs a finite eta: without disks the hull cells are unbounded"
                        .into(),
                ))
            }
            Boundary::Walls(r) | Boundary::Periodic(r) => r.validate()?,
            Boundary::Free => {}
        }
        let r2 = h.iter().map(|&x| (eta * x) * (eta * x)).collect();
        Ok(Self {
            n,
            boundary,
            eta,
            r2,
            kin: None,
            images: Images::default(),
            vertex: (0..n as u32).collect(),
            vslot: Vec::new(),
            bounds: Vec::new(),
            scratch: Vec::new(),
            ptr: vec![0; n + 1],
            nbr: Vec::new(),
            w_out: Vec::new(),
            w_in: Vec::new(),
            lap: Vec::new(),
            areas: vec![0.0; n],
            diag: vec![[0.0; 2]; n],
            arc: vec![[0.0; 2]; n],
            wall: vec![[0.0; 2]; n],
            moments: vec![([0.0; 2], 0.0); n],
            surface: vec![false; n],
            mass: vec![0.0; n],
            ready: false,
        })
    }

    /// Number of particles.
    #[must_use]
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no particles (never).
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    /// The boundary.
    #[must_use]
    pub fn boundary(&self) -> Boundary {
        self.boundary
    }

    /// The disk factor `η`.
    #[must_use]
    pub fn eta(&self) -> f64 {
        self.eta
    }

    /// The triangulation (of the particles; in the periodic closure, of the particles and
    /// their ghost images), if [`VoronoiGeometry::update`] has run.
    #[must_use]
    pub fn triangulation(&self) -> Option<&KineticDelaunay> {
        self.kin.as_ref()
    }

    /// Update everything for the new `positions` (see the module docs).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for a wrong number of positions, a position outside the
    /// walls or the period, or an unbounded cell; [`Error::NonFinite`]; the errors of a
    /// fresh triangulation (duplicate or collinear positions). After an error the next
    /// call starts afresh.
    pub fn update(&mut self, positions: &[[f64; 2]]) -> Result<StepReport> {
        let r = self.try_update(positions);
        if r.is_err() {
            self.ready = false;
            self.kin = None;
        }
        r
    }

    fn try_update(&mut self, positions: &[[f64; 2]]) -> Result<StepReport> {
        if positions.len() != self.n {
            return Err(Error::InvalidInput(format!(
                "{} positions for a geometry of {} particles",
                positions.len(),
                self.n
            )));
        }
        check_finite(positions)?;
        let mut report = StepReport::default();
        match self.boundary {
            Boundary::Free => {
                report.triangulation = self.triangulate(positions)?;
                self.cells(positions.len())?;
            }
            Boundary::Walls(rect) => {
                crate::geometry::voronoi::check_inside(positions, rect)?;
                report.triangulation = self.triangulate(positions)?;
                self.cells(positions.len())?;
            }
            Boundary::Periodic(rect) => {
                if let Some(i) = positions.iter().position(|p| {
                    !(p[0] >= rect.x0 && p[0] < rect.x1 && p[1] >= rect.y0 && p[1] < rect.y1)
                }) {
                    return Err(Error::InvalidInput(format!(
                        "position {i} = {:?} lies outside the period [{}, {}) x [{}, {}); wrap it",
                        positions[i], rect.x0, rect.x1, rect.y0, rect.y1
                    )));
                }
                self.periodic(positions, rect, &mut report)?;
            }
        }
        let (s, p) = self
            .scratch
            .iter()
            .fold((0, 0), |(s, p), x| (s + x.surface, p + x.polygon));
        report.surface_cells = s;
        report.polygon_cells = p;
        self.ready = true;
        Ok(report)
    }

    /// Flips or a first build on `points` (the particles, or the extended periodic set).
    fn triangulate_points(
        kin: &mut Option<KineticDelaunay>,
        pts: &[[f64; 2]],
    ) -> Result<UpdateReport> {
        match kin {
            Some(k) if k.len() == pts.len() => k.update(pts),
            _ => {
                *kin = Some(KineticDelaunay::new(pts)?);
                Ok(UpdateReport {
                    rebuilt: Some(RebuildReason::Initial),
                    ..UpdateReport::default()
                })
            }
        }
    }

    fn triangulate(&mut self, positions: &[[f64; 2]]) -> Result<UpdateReport> {
        Self::triangulate_points(&mut self.kin, positions)
    }

    /// The periodic closure: continue the ghost images, or rebuild them.
    fn periodic(&mut self, x: &[[f64; 2]], rect: Rect, report: &mut StepReport) -> Result<()> {
        let (lx, ly) = (rect.width(), rect.height());
        let fresh = self.images.origin.is_empty() || !self.ready;
        if !fresh && self.continue_images(x, lx, ly) {
            report.triangulation = Self::triangulate_points(&mut self.kin, &self.images.ext)?;
            let nv = self.images.ext.len();
            self.cells(nv)?;
            let slack = self.images.margin - self.images.moved;
            if self.scratch.iter().all(|s| s.failed.is_none()) && self.needed() <= slack {
                return Ok(());
            }
        }
        // (re)build the images, growing the margin until every cell is exact
        report.periodic_rebuild = true;
        #[allow(clippy::cast_precision_loss)]
        let mut m = (INITIAL_MARGIN * (rect.area() / self.n as f64).sqrt()).max(self.images.margin);
        for _ in 0..10 {
            self.build_images(x, rect, m)?;
            self.kin = None;
            report.triangulation = Self::triangulate_points(&mut self.kin, &self.images.ext)?;
            let nv = self.images.ext.len();
            self.cells(nv)?;
            let needed = self.needed();
            let ok = self.scratch.iter().all(|s| s.failed.is_none()) && needed <= m;
            if ok {
                // leave room for the particles to move before the next rebuild
                self.images.margin = m.max(1.5 * needed);
                return Ok(());
            }
            m = if needed.is_finite() {
                (2.0 * m).max(1.05 * needed)
            } else {
                2.0 * m
            };
        }
        Err(Error::InvalidInput(format!(
            "periodic closure: no ghost margin up to {m} closes every cell"
        )))
    }

    fn needed(&self) -> f64 {
        self.scratch.iter().map(|s| s.needed).fold(0.0, f64::max)
    }

    /// Ghost images of `x` within `margin` of the period, and every particle's vertex.
    fn build_images(&mut self, x: &[[f64; 2]], rect: Rect, margin: f64) -> Result<()> {
        let ext = periodic_extension(x, rect, margin)?;
        let im = &mut self.images;
        let (lx, ly) = (rect.width(), rect.height());
        im.margin = margin;
        im.origin.clear();
        im.shift.clear();
        for (j, p) in ext.points.iter().enumerate() {
            let o = ext.origin[j];
            im.origin.push(o as u32);
            #[allow(clippy::cast_possible_truncation)]
            im.shift.push([
                ((p[0] - x[o][0]) / lx).round() as i32,
                ((p[1] - x[o][1]) / ly).round() as i32,
            ]);
        }
        im.ptr.clear();
        im.ptr.resize(self.n + 1, 0);
        for &o in &im.origin {
            im.ptr[o as usize + 1] += 1;
        }
        for i in 0..self.n {
            im.ptr[i + 1] += im.ptr[i];
        }
        im.list.clear();
        im.list.resize(im.origin.len(), 0);
        let mut fill = im.ptr[..self.n].to_vec();
        for (j, &o) in im.origin.iter().enumerate() {
            im.list[fill[o as usize]] = j as u32;
            fill[o as usize] += 1;
        }
        im.wraps.clear();
        im.wraps.resize(self.n, [0; 2]);
        im.last.clear();
        im.last.extend_from_slice(x);
        im.start.clear();
        im.start.extend_from_slice(x);
        im.moved = 0.0;
        im.ext = ext.points;
        // the originals are vertices 0..n
        self.vertex.clear();
        self.vertex.extend(0..self.n as u32);
        Ok(())
    }

    /// Move the images with their particles (continuously across the period); `false`
    /// if a particle's vertex in the period is not among its images.
    fn continue_images(&mut self, x: &[[f64; 2]], lx: f64, ly: f64) -> bool {
        let im = &mut self.images;
        let mut moved: f64 = 0.0;
        for i in 0..self.n {
            let (old, w) = (im.last[i], &mut im.wraps[i]);
            // periods crossed: keep x + w L continuous
            #[allow(clippy::cast_possible_truncation)]
            let step = [
                ((old[0] - x[i][0]) / lx).round() as i32,
                ((old[1] - x[i][1]) / ly).round() as i32,
            ];
            w[0] += step[0];
            w[1] += step[1];
            let u = [
                x[i][0] + f64::from(w[0]) * lx,
                x[i][1] + f64::from(w[1]) * ly,
            ];
            moved = moved
                .max((u[0] - im.start[i][0]).abs())
                .max((u[1] - im.start[i][1]).abs());
            im.last[i] = x[i];
        }
        im.moved = moved;
        for (j, p) in im.ext.iter_mut().enumerate() {
            let o = im.origin[j] as usize;
            let (w, s) = (im.wraps[o], im.shift[j]);
            *p = [
                x[o][0] + f64::from(w[0] + s[0]) * lx,
                x[o][1] + f64::from(w[1] + s[1]) * ly,
            ];
        }
        for i in 0..self.n {
            let w = im.wraps[i];
            let found = im.list[im.ptr[i]..im.ptr[i + 1]]
                .iter()
                .find(|&&j| im.shift[j as usize] == [-w[0], -w[1]]);
            match found {
                Some(&j) => self.vertex[i] = j,
                None => return false,
            }
        }
        true
    }

    /// The cells, derivatives and FEM data of every particle from the current
    /// triangulation of `nv` vertices.
    fn cells(&mut self, nv: usize) -> Result<()> {
        let Some(kin) = self.kin.as_ref() else {
            return Err(Error::InvalidInput("no triangulation".into()));
        };
        kin.vertex_slots(&mut self.vslot);
        debug_assert_eq!(self.vslot.len(), nv);
        let tris = kin.slots();
        let pts = kin.points();
        let n = self.n;
        let nchunks = n.div_ceil(CHUNK);
        self.scratch.resize_with(nchunks, Scratch::default);
        // degrees
        let (vertex, vslot) = (&self.vertex, &self.vslot);
        self.ptr[0] = 0;
        self.ptr[1..]
            .par_chunks_mut(CHUNK)
            .zip(self.scratch.par_iter_mut())
            .enumerate()
            .for_each(|(c, (deg, s))| {
                for (x, d) in deg.iter_mut().enumerate() {
                    let v = vertex[c * CHUNK + x];
                    *d = if ring_of(tris, v, vslot[v as usize], &mut s.ring) {
                        s.ring.iter().filter(|&&u| u != GHOST).count()
                    } else {
                        0
                    };
                }
            });
        for a in 0..n {
            self.ptr[a + 1] += self.ptr[a];
        }
        let nnz = self.ptr[n];
        self.nbr.resize(nnz, 0);
        self.w_out.resize(nnz, [0.0; 2]);
        self.w_in.resize(nnz, [0.0; 2]);
        self.lap.resize(nnz, 0.0);
        self.bounds.clear();
        self.bounds
            .extend((0..=nchunks).map(|c| self.ptr[(c * CHUNK).min(n)]));
        let bounds = &self.bounds;
        let ptr = &self.ptr;
        let r2 = &self.r2;
        let im = &self.images;
        let periodic = matches!(self.boundary, Boundary::Periodic(_));
        let (walls, period) = match self.boundary {
            Boundary::Walls(r) => (Some(r), None),
            Boundary::Periodic(r) => (None, Some(r)),
            Boundary::Free => (None, None),
        };
        let origin = |v: u32| -> usize {
            if periodic {
                im.origin[v as usize] as usize
            } else {
                v as usize
            }
        };
        split_at_bounds(&mut self.nbr, bounds)
            .into_par_iter()
            .zip(split_at_bounds(&mut self.w_out, bounds))
            .zip(split_at_bounds(&mut self.w_in, bounds))
            .zip(split_at_bounds(&mut self.lap, bounds))
            .zip(self.areas.par_chunks_mut(CHUNK))
            .zip(self.diag.par_chunks_mut(CHUNK))
            .zip(self.arc.par_chunks_mut(CHUNK))
            .zip(self.wall.par_chunks_mut(CHUNK))
            .zip(self.moments.par_chunks_mut(CHUNK))
            .zip(self.surface.par_chunks_mut(CHUNK))
            .zip(self.mass.par_chunks_mut(CHUNK))
            .zip(self.scratch.par_iter_mut())
            .enumerate()
            .for_each(
                |(
                    c,
                    (((((((((((nb, wo), wi), lp), ar), dg), arc), wall), mom), surf), mass), s),
                )| {
                    let base = bounds[c];
                    s.surface = 0;
                    s.polygon = 0;
                    s.needed = 0.0;
                    s.failed = None;
                    for x in 0..ar.len() {
                        let a = c * CHUNK + x;
                        let v = vertex[a];
                        let pa = pts[v as usize];
                        let (k0, k1) = (ptr[a] - base, ptr[a + 1] - base);
                        if k0 == k1 || !ring_of(tris, v, vslot[v as usize], &mut s.ring) {
                            s.failed.get_or_insert(a);
                            continue;
                        }
                        canonical_start(&mut s.ring, origin);
                        let ring = &s.ring;
                        let m = ring.len();
                        if periodic && ring.contains(&GHOST) {
                            s.failed.get_or_insert(a);
                            s.needed = f64::INFINITY;
                            continue;
                        }
                        // FEM triangles of the ring: (v, ring[i], ring[i + 1])
                        s.fem_tri.clear();
                        let mut m_a = 0.0;
                        for i in 0..m {
                            let (p, q) = (ring[i], ring[(i + 1) % m]);
                            if p == GHOST || q == GHOST {
                                s.fem_tri.push(false);
                                continue;
                            }
                            let (pp, pq) = (pts[p as usize], pts[q as usize]);
                            let r2min = r2[a].min(r2[origin(p)]).min(r2[origin(q)]);
                            let ok = fem_triangle([v, p, q], [pa, pp, pq], r2min);
                            s.fem_tri.push(ok);
                            if ok {
                                m_a += cross(sub(pp, pa), sub(pq, pa)) / 6.0;
                            }
                            if let Some(rect) = period {
                                // reach of the circumdisk beyond the period rectangle
                                let (e, f) = (sub(pp, pa), sub(pq, pa));
                                let dd = 2.0 * cross(e, f);
                                let (e2, f2) =
                                    (e[0] * e[0] + e[1] * e[1], f[0] * f[0] + f[1] * f[1]);
                                let cc =
                                    [(f[1] * e2 - e[1] * f2) / dd, (e[0] * f2 - f[0] * e2) / dd];
                                let rho = cc[0].hypot(cc[1]);
                                let (cx, cy) = (pa[0] + cc[0], pa[1] + cc[1]);
                                let reach = (rect.x0 - (cx - rho))
                                    .max(cx + rho - rect.x1)
                                    .max(rect.y0 - (cy - rho))
                                    .max(cy + rho - rect.y1);
                                s.needed = s.needed.max(reach);
                            }
                        }
                        mass[x] = m_a;
                        s.fan.clear();
                        let mut k = k0;
                        for i in 0..m {
                            let b = ring[i];
                            if b == GHOST {
                                continue;
                            }
                            let (l, r) = (ring[(i + 1) % m], ring[(i + m - 1) % m]);
                            let pb = pts[b as usize];
                            s.fan.push(fan_edge(ring, i, pts, pa, r2[origin(b)]));
                            let mut w = 0.0;
                            if s.fem_tri[i] {
                                w += cot_at(pa, pb, pts[l as usize]);
                            }
                            if s.fem_tri[(i + m - 1) % m] {
                                w += cot_at(pa, pb, pts[r as usize]);
                            }
                            lp[k] = 0.5 * w;
                            nb[k] = origin(b) as u32;
                            k += 1;
                        }
                        debug_assert_eq!(k, k1);
                        match closed_cell(
                            &s.fan,
                            r2[a],
                            local_walls(walls, pa),
                            &mut s.cell,
                            &mut wo[k0..k1],
                            &mut wi[k0..k1],
                            None,
                        ) {
                            Ok(g) => {
                                ar[x] = g.area;
                                dg[x] = g.diag;
                                arc[x] = g.arc;
                                wall[x] = g.wall;
                                mom[x] = (g.moment, g.inertia);
                                surf[x] = g.surface;
                                s.surface += usize::from(g.surface);
                                s.polygon += usize::from(g.polygon);
                            }
                            Err(_) => {
                                s.failed.get_or_insert(a);
                            }
                        }
                    }
                },
            );
        if !periodic {
            if let Some(a) = self.scratch.iter().find_map(|s| s.failed) {
                return Err(Error::InvalidInput(format!(
                    "the cell of particle {a} is unbounded: close the cells with a finite eta \
                     or with walls"
                )));
            }
        }
        Ok(())
    }

    fn check_ready(&self) -> Result<()> {
        if self.ready {
            Ok(())
        } else {
            Err(Error::InvalidInput(
                "the geometry has not been computed: call update(positions) first".into(),
            ))
        }
    }

    /// Cell areas `V_a`.
    #[must_use]
    pub fn areas(&self) -> &[f64] {
        &self.areas
    }

    /// Whether each cell has an arc (its particle is on the free surface).
    #[must_use]
    pub fn free_surface(&self) -> &[bool] {
        &self.surface
    }

    /// `∫ n dl` over the arcs of each cell: the free surface's outward normal times its
    /// length (zero inside the fluid).
    #[must_use]
    pub fn arc_vectors(&self) -> &[[f64; 2]] {
        &self.arc
    }

    /// `Σ ℓ n` over the wall pieces of each cell (the wall's share of the cell boundary).
    #[must_use]
    pub fn wall_vectors(&self) -> &[[f64; 2]] {
        &self.wall
    }

    /// First moment of each cell about its particle, `M_a = ∫_{C_a} (x − r_a) dx =
    /// V_a (x̄_a − r_a)` (`x̄_a` the centroid), and its polar second moment
    /// `J_a = ∫_{C_a} |x − r_a|² dx`. With equal disk radii `R`,
    /// `∂/∂r_a Σ_b (J_b − R² V_b) = −2 M_a` (see
    /// [`crate::geometry::voronoi::free_surface`]): the centroidal offset is the gradient
    /// of the cells' moment of inertia.
    #[must_use]
    pub fn moments(&self) -> &[([f64; 2], f64)] {
        &self.moments
    }

    /// FEM lumped masses `m_a` (see the module docs for the triangles used).
    #[must_use]
    pub fn lumped_mass(&self) -> &[f64] {
        &self.mass
    }

    /// The rows of the volume derivatives.
    #[must_use]
    pub fn derivatives(&self) -> Derivatives<'_> {
        Derivatives {
            ptr: &self.ptr,
            nbr: &self.nbr,
            dva_drb: &self.w_out,
            dvb_dra: &self.w_in,
            diag: &self.diag,
        }
    }

    /// The FEM lumped-Laplacian weights and masses.
    #[must_use]
    pub fn fem_weights(&self) -> FemWeights<'_> {
        FemWeights {
            ptr: &self.ptr,
            nbr: &self.nbr,
            weights: &self.lap,
            mass: &self.mass,
        }
    }

    fn check_len(&self, what: &str, len: usize) -> Result<()> {
        self.check_ready()?;
        if len == self.n {
            Ok(())
        } else {
            Err(Error::InvalidInput(format!(
                "{what} has length {len}, expected {} (one per particle)",
                self.n
            )))
        }
    }

    /// The pressure force of eq. 4.14, `out[a] = Σ_b p_b ∂V_b/∂r_a` (`b = a` included).
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for lengths other than the number of particles, or before
    /// the first [`VoronoiGeometry::update`].
    pub fn pressure_force(&self, p: &[f64], out: &mut [[f64; 2]]) -> Result<()> {
        self.check_len("p", p.len())?;
        self.check_len("out", out.len())?;
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (x, f) in o.iter_mut().enumerate() {
                let a = c * CHUNK + x;
                let d = self.diag[a];
                let mut s = [p[a] * d[0], p[a] * d[1]];
                for k in self.ptr[a]..self.ptr[a + 1] {
                    let (pb, w) = (p[self.nbr[k] as usize], self.w_in[k]);
                    s[0] += pb * w[0];
                    s[1] += pb * w[1];
                }
                *f = s;
            }
        });
        Ok(())
    }

    /// The volume rate of eq. 4.6, `out[a] = Σ_b ∂V_a/∂r_b · v_b` (`b = a` included).
    ///
    /// # Errors
    /// As [`VoronoiGeometry::pressure_force`].
    pub fn volume_rate(&self, v: &[[f64; 2]], out: &mut [f64]) -> Result<()> {
        self.check_len("v", v.len())?;
        self.check_len("out", out.len())?;
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (x, r) in o.iter_mut().enumerate() {
                let a = c * CHUNK + x;
                let d = self.diag[a];
                let mut s = d[0] * v[a][0] + d[1] * v[a][1];
                for k in self.ptr[a]..self.ptr[a + 1] {
                    let (vb, w) = (v[self.nbr[k] as usize], self.w_out[k]);
                    s += w[0] * vb[0] + w[1] * vb[1];
                }
                *r = s;
            }
        });
        Ok(())
    }

    /// The FEM lumped Laplacian of a vector field,
    /// `out[a] = (1/m_a) Σ_b Λ_ab (f_b − f_a)` (zero where `m_a = 0`).
    ///
    /// # Errors
    /// As [`VoronoiGeometry::pressure_force`].
    pub fn laplacian(&self, f: &[[f64; 2]], out: &mut [[f64; 2]]) -> Result<()> {
        self.check_len("f", f.len())?;
        self.check_len("out", out.len())?;
        out.par_chunks_mut(CHUNK).enumerate().for_each(|(c, o)| {
            for (x, r) in o.iter_mut().enumerate() {
                let a = c * CHUNK + x;
                let fa = f[a];
                let mut s = [0.0; 2];
                for k in self.ptr[a]..self.ptr[a + 1] {
                    let (fb, w) = (f[self.nbr[k] as usize], self.lap[k]);
                    s[0] += w * (fb[0] - fa[0]);
                    s[1] += w * (fb[1] - fa[1]);
                }
                let m = self.mass[a];
                *r = if m > 0.0 {
                    [s[0] / m, s[1] / m]
                } else {
                    [0.0; 2]
                };
            }
        });
        Ok(())
    }

    /// `∂V_a/∂r_b` as `[x, y]` components, each an `n × n` CSR matrix with rows `a` (the
    /// cell) and columns `b` (the particle moved), duplicates summed — the shape of
    /// [`crate::geometry::voronoi::Dual::volume_gradient`]. Allocates.
    ///
    /// # Errors
    /// Before the first [`VoronoiGeometry::update`].
    pub fn volume_gradient(&self) -> Result<[Csr; 2]> {
        self.check_ready()?;
        let build = |c: usize| {
            Csr::from_row_fn(self.n, self.n, |a, row| {
                row.push(a, self.diag[a][c]);
                for k in self.ptr[a]..self.ptr[a + 1] {
                    row.push(self.nbr[k] as usize, self.w_out[k][c]);
                }
            })
        };
        Ok([build(0), build(1)])
    }
}

#[cfg(test)]
mod tests;
