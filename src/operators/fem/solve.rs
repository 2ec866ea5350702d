//! Sparse solves with the consistent mass matrix and the stiffness matrix: the full-mass
//! Laplacian `g = m⁻¹ Λ f` and the inverse (Poisson) problem `Λ f = m g`.
//!
//! The Poisson problem factors the symmetric positive definite `−Λ_II` (over the
//! non-boundary nodes `I`) once with faer's sparse Cholesky. The mass system of the full
//! Laplacian (`m_II`, or its boundary-rule variant) is factorised the same way (Cholesky,
//! or LU for the non-symmetric `Extrapolate` system) below [`ITERATIVE_MIN`] interior
//! nodes; above, it is solved per application by Jacobi-preconditioned conjugate
//! gradients or BiCGSTAB ([`crate::linalg::krylov`]: the mass matrix is spectrally equivalent to
//! its diagonal, so ~30 iterations reach round-off for any `N`, while a 2D factorisation
//! grows like `N^1.5`: 60 s at 1e6 nodes). Should the iterations not converge, the
//! direct factor is made then and used instead.

use std::sync::OnceLock;

use faer::linalg::solvers::Solve;
use faer::sparse::linalg::solvers::{Llt, Lu};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::Side;

use super::Mesh;
use crate::error::{Error, Result};
use crate::linalg::sparse::Csr;

/// How the full-mass Laplacian treats the mass coupling `m_IB` between evaluated
/// (interior) nodes `I` and Dirichlet (boundary) nodes `B`.
///
/// The Galerkin equations are `Σ_b m_ab g_b = (Λ f)_a` for interior `a`; they involve
/// the unknown Laplacian `g_B` on the boundary, whose own rows of `Λ` are not a
/// Laplacian (they miss the boundary term of Gauss' theorem). In the document
/// (§5.3.1–5.3.2) the boundary particles carry `f`, are neighbours, and "the Laplacian is
/// not computed on them"; §4.2.2 introduces boundary nodes "that then do not appear in
/// the matrices". Two rules follow:
///
/// Measured with the docs/definitions.md §4 layouts (relative L2 over the interior, random 1D nodes,
/// 3 seeds): `Extrapolate` converges as `N⁻¹·⁹` for both `sin 2πx` (where `g_B = 0`) and
/// `cos 2πx` (where `g_B = −1`); `Lump` as `N⁻¹·⁵` on `sin 2πx` (its `O(h)` error next to
/// the boundary is `h g'(0)`); `Exclude` with `g_B = 0` as `N⁻¹·⁹` on `sin 2πx` but only
/// `N⁻⁰·⁵` on `cos 2πx` (an `O(1)` error next to the boundary). Hence the default
/// `Extrapolate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassBoundaryRule {
    /// `g_B` is extrapolated linearly from the interior: `g_B = Σ_i W_Bi g_i`, with `W`
    /// the least-squares linear fit `g(x) ≈ c₀ + c·(x − x_B)` over the interior nodes
    /// within two mesh edges of `B`, evaluated at `x_B` (`W_B = e₀ᵀ (XᵀX)⁻¹ Xᵀ`). Then
    /// `(m_II + m_IB W) g_I = (Λ f)_I`, solved by sparse LU (the matrix is not
    /// symmetric). Needs no boundary data, is exact whenever `g` is linear — so on every
    /// cubic in 1D, for any node set — and second order next to the boundary. Where the
    /// fit is singular (fewer than `d + 1` affinely independent interior nodes around
    /// `B`), `W_B` falls back to the mean of those nodes.
    #[default]
    Extrapolate,
    /// Boundary couplings are lumped onto the diagonal (the document's lumping of
    /// §4.2.1, "sum the elements of each row onto the diagonal", applied to the columns
    /// of the boundary nodes only): `(m_II + diag(m_IB 1)) g_I = (Λ f)_I`, i.e. `g_B` is
    /// taken equal to `g` at the interior node it couples to. Needs no boundary data for
    /// `g`, is exact whenever `g` is constant (so on every quadratic in 1D, for any node
    /// set), and is first-order accurate in the rows next to the boundary.
    Lump,
    /// Boundary nodes do not appear in the mass matrix:
    /// `m_II g_I = (Λ f)_I − m_IB g_B` with `g_B` given ([`FullLaplacian::apply_with_boundary`])
    /// or zero ([`FullLaplacian::apply`]) — exact Dirichlet data for `g`, or the
    /// homogeneous data that the document's FEM test functions satisfy
    /// (`g = −sin 2πx`, `−2 sin 2πx sin 2πy` vanish on the boundary). With exact `g_B`
    /// this rule is exact on cubics in 1D for any node set (see the tests).
    Exclude,
}

impl MassBoundaryRule {
    /// Parse `"extrapolate"`, `"lump"` or `"exclude"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for any other name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "extrapolate" => Ok(Self::Extrapolate),
            "lump" => Ok(Self::Lump),
            "exclude" => Ok(Self::Exclude),
            _ => Err(Error::InvalidInput(format!(
                "boundary_rule must be 'extrapolate', 'lump' or 'exclude', got {name:?}"
            ))),
        }
    }

    /// The name [`MassBoundaryRule::from_name`] parses.
    #[must_use]
    pub fn name(self) -> &'static str {
        match self {
            Self::Extrapolate => "extrapolate",
            Self::Lump => "lump",
            Self::Exclude => "exclude",
        }
    }
}

/// Mass matrix used on the right-hand side of the Poisson problem.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassKind {
    /// `m₀ g` with the lumped mass.
    #[default]
    Lumped,
    /// `m g` with the consistent mass matrix.
    Full,
}

impl MassKind {
    /// Parse `"lumped"` or `"full"`.
    ///
    /// # Errors
    /// [`Error::InvalidInput`] for any other name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "lumped" => Ok(Self::Lumped),
            "full" => Ok(Self::Full),
            _ => Err(Error::InvalidInput(format!(
                "mass must be 'lumped' or 'full', got {name:?}"
            ))),
        }
    }
}

/// Interior/boundary split of the nodes: `interior[k]` is the node of compact index `k`,
/// `compact[a]` the compact index of node `a` (`usize::MAX` on the boundary).
#[derive(Debug, Clone)]
struct Split {
    interior: Vec<usize>,
    compact: Vec<usize>,
}

impl Split {
    fn new(n: usize, boundary: Option<&[bool]>) -> Self {
        let mut compact = vec![usize::MAX; n];
        let mut interior = Vec::with_capacity(n);
        for a in 0..n {
            if !boundary.is_some_and(|b| b[a]) {
                compact[a] = interior.len();
                interior.push(a);
            }
        }
        Self { interior, compact }
    }

    /// The principal submatrix `A_II` in compact indices, `scale · A_II + diag(extra)`.
    fn submatrix(&self, a: &Csr, scale: f64, extra: Option<&[f64]>) -> Csr {
        let ni = self.interior.len();
        Csr::from_row_fn(ni, ni, |r, row| {
            let (cols, vals) = a.row(self.interior[r]);
            for (&j, &v) in cols.iter().zip(vals) {
                let c = self.compact[j];
                if c != usize::MAX {
                    row.push(c, scale * v);
                }
            }
            if let Some(d) = extra {
                row.push(r, d[r]);
            }
        })
    }
}

/// Sparse Cholesky of a symmetric positive definite [`Csr`] (full storage).
fn cholesky(a: &Csr, what: &str) -> Result<Llt<usize, f64>> {
    // A symmetric matrix in CSR form is its own CSC form.
    let sym = SymbolicSparseColMatRef::new_checked(a.nrows, a.ncols, &a.indptr, None, &a.indices);
    SparseColMatRef::new(sym, &a.data)
        .sp_cholesky(Side::Lower)
        .map_err(|e| Error::Singular(format!("{what} is not positive definite ({e:?})")))
}

fn solve_in_place(llt: &Llt<usize, f64>, rhs: &mut [f64]) {
    llt.solve_in_place(faer::ColMut::from_slice_mut(rhs));
}

/// Interior nodes from which [`MassSolver::Auto`] solves the mass system iteratively.
pub const ITERATIVE_MIN: usize = 20_000;

/// Relative residual `‖b − A x‖₂ / ‖b‖₂` at which the mass iterations stop.
const KRYLOV_TOL: f64 = 1e-13;

/// Iterations after which the mass iterations give up (and the direct factor is used).
const KRYLOV_MAX_ITER: usize = 300;

/// How [`Mesh::full_laplacian_with`] solves the mass system.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum MassSolver {
    /// Direct below [`ITERATIVE_MIN`] interior nodes, iterative from there on.
    #[default]
    Auto,
    /// Sparse Cholesky (symmetric rules) or LU (`Extrapolate`), factorised once.
    Direct,
    /// Jacobi-preconditioned CG or BiCGSTAB per application ([`crate::linalg::krylov`]).
    Iterative,
}

/// A square system ready to solve: Cholesky when symmetric, LU otherwise, or Krylov
/// iterations with a direct fallback.
#[derive(Debug, Clone)]
enum Factor {
    Llt(Llt<usize, f64>),
    /// LU of `Aᵀ` (the CSR arrays of `A` read as CSC); solves use the transpose.
    LuOfTranspose(Box<Lu<usize, f64>>),
    /// Jacobi-preconditioned iterations on `a`; the direct factor is made on the first
    /// solve that does not converge.
    Krylov {
        a: Csr,
        inv_diag: Vec<f64>,
        symmetric: bool,
        what: &'static str,
        fallback: OnceLock<std::result::Result<Box<Factor>, Error>>,
        /// `aᵀ`, made on the first transposed solve of a non-symmetric system.
        transposed: OnceLock<Box<Csr>>,
    },
}

impl Factor {
    /// The solver of `a` (symmetric positive definite if `symmetric`) chosen by `solver`.
    fn new(a: Csr, symmetric: bool, solver: MassSolver, what: &'static str) -> Result<Self> {
        let iterative = match solver {
            MassSolver::Auto => a.nrows >= ITERATIVE_MIN,
            MassSolver::Direct => false,
            MassSolver::Iterative => true,
        };
        if iterative {
            if let Some(inv_diag) = crate::linalg::krylov::inverse_diagonal(&a) {
                return Ok(Factor::Krylov {
                    a,
                    inv_diag,
                    symmetric,
                    what,
                    fallback: OnceLock::new(),
                    transposed: OnceLock::new(),
                });
            }
        }
        Self::direct(&a, symmetric, what)
    }

    fn direct(a: &Csr, symmetric: bool, what: &str) -> Result<Self> {
        if symmetric {
            Ok(Factor::Llt(cholesky(a, what)?))
        } else {
            Self::lu(a, what)
        }
    }

    fn lu(a: &Csr, what: &str) -> Result<Self> {
        let sym =
            SymbolicSparseColMatRef::new_checked(a.nrows, a.ncols, &a.indptr, None, &a.indices);
        SparseColMatRef::new(sym, &a.data)
            .sp_lu()
            .map(|lu| Factor::LuOfTranspose(Box::new(lu)))
            .map_err(|e| Error::Singular(format!("{what} is singular ({e:?})")))
    }

    /// A direct factor that produces non-finite values is singular in practice (faer's
    /// sparse LU does not report a zero pivot): test it once on `n` ones, so that the
    /// error comes at construction, not at the first application.
    fn verify(&self, n: usize, what: &str) -> Result<()> {
        if matches!(self, Factor::Krylov { .. }) {
            return Ok(());
        }
        let mut x = vec![1.0; n];
        self.solve_in_place(&mut x, false)?;
        if x.iter().all(|v| v.is_finite()) {
            Ok(())
        } else {
            Err(Error::Singular(format!(
                "{what} is singular (its factorisation produces non-finite values; a \
                 degenerate mesh?)"
            )))
        }
    }

    /// Solve `A x = rhs` (`transpose`: `Aᵀ x = rhs`) in place.
    fn solve_in_place(&self, rhs: &mut [f64], transpose: bool) -> Result<()> {
        match self {
            Factor::Llt(l) => solve_in_place(l, rhs),
            // the LU is of Aᵀ: its transposed solve solves A x = b
            Factor::LuOfTranspose(lu) => {
                let col = faer::ColMut::from_slice_mut(rhs);
                if transpose {
                    lu.solve_in_place(col);
                } else {
                    lu.solve_transpose_in_place(col);
                }
            }
            Factor::Krylov {
                a,
                inv_diag,
                symmetric,
                what,
                fallback,
                transposed,
            } => {
                let solve = if *symmetric {
                    crate::linalg::krylov::pcg
                } else {
                    crate::linalg::krylov::bicgstab
                };
                // diag(Aᵀ) = diag(A): the same Jacobi preconditioner
                let m = if transpose && !*symmetric {
                    transposed.get_or_init(|| Box::new(a.transpose()))
                } else {
                    a
                };
                match solve(m, inv_diag, rhs, KRYLOV_TOL, KRYLOV_MAX_ITER) {
                    Some((x, _)) => rhs.copy_from_slice(&x),
                    None => {
                        let f = fallback
                            .get_or_init(|| Self::direct(a, *symmetric, what).map(Box::new));
                        match f {
                            Ok(f) => f.solve_in_place(rhs, transpose)?,
                            Err(e) => return Err(e.clone()),
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The extrapolation weights of [`MassBoundaryRule::Extrapolate`]: for boundary node `B`
/// (the `k`-th, in index order) `(i, W_Bi)` pairs with compact interior indices `i`,
/// in `ptr[k]..ptr[k+1]` of `entries`.
fn extrapolation_weights(mesh: &Mesh, mass: &Csr, split: &Split, boundary: &[bool]) -> Csr {
    let d = mesh.dim();
    let bnodes: Vec<usize> = (0..mesh.num_nodes()).filter(|&a| boundary[a]).collect();
    Csr::from_row_fn(bnodes.len(), split.interior.len(), |k, row| {
        let b = bnodes[k];
        let xb = mesh.node(b);
        // Interior nodes within two mesh edges of b (the mass pattern is the adjacency).
        let mut near: Vec<usize> = Vec::new();
        for &j in mass.row(b).0 {
            for &c in mass.row(j).0 {
                if !boundary[c] {
                    near.push(c);
                }
            }
        }
        near.sort_unstable();
        near.dedup();
        if near.is_empty() {
            return;
        }
        // Least squares in coordinates scaled by the farthest node: w = X (XᵀX)⁻¹ e₀.
        let scale = near
            .iter()
            .map(|&c| {
                let xc = mesh.node(c);
                (0..d).map(|i| (xc[i] - xb[i]).powi(2)).sum::<f64>().sqrt()
            })
            .fold(0.0, f64::max);
        let feat = |c: usize| {
            let xc = mesh.node(c);
            let mut v = [1.0, 0.0, 0.0];
            for i in 0..d {
                v[i + 1] = (xc[i] - xb[i]) / scale;
            }
            v
        };
        let mut normal = nalgebra::Matrix3::<f64>::zeros();
        for &c in &near {
            let v = feat(c);
            for r in 0..=d {
                for s in 0..=d {
                    normal[(r, s)] += v[r] * v[s];
                }
            }
        }
        for r in d + 1..3 {
            normal[(r, r)] = 1.0;
        }
        let coef = normal
            .cholesky()
            .filter(|ch| {
                // Reject nearly singular fits (e.g. collinear neighbours in 2D).
                let l = ch.l();
                let (lo, hi) = (0..3).fold((f64::INFINITY, 0.0f64), |(lo, hi), i| {
                    (lo.min(l[(i, i)]), hi.max(l[(i, i)]))
                });
                lo > 1e-6 * hi
            })
            .map(|ch| ch.solve(&nalgebra::Vector3::new(1.0, 0.0, 0.0)));
        for &c in &near {
            let w = match &coef {
                Some(cf) => {
                    let v = feat(c);
                    (0..=d).map(|r| v[r] * cf[r]).sum()
                }
                None => 1.0 / near.len() as f64,
            };
            row.push(split.compact[c], w);
        }
    })
}

fn check_values(v: &[f64], n: usize, what: &str) -> Result<()> {
    if v.len() != n {
        return Err(Error::InvalidInput(format!(
            "{what} has length {}, expected one value per node ({n})",
            v.len()
        )));
    }
    if let Some(i) = v.iter().position(|x| !x.is_finite()) {
        return Err(Error::InvalidInput(format!(
            "{what} is not finite at node {i}"
        )));
    }
    Ok(())
}

/// The full-mass FEM Laplacian `g = m⁻¹ Λ f` (`fem-full`), with the mass system
/// factorised once, or solved iteratively per application on large meshes (see the module
/// docs and [`MassSolver`]).
///
/// Without a boundary mask every node is evaluated: `m g = Λ f` over all nodes. With a
/// mask, the interior equations are solved as described by [`MassBoundaryRule`], and the
/// output is 0 at boundary nodes (as the empty boundary rows of the lumped Laplacian).
///
/// ```
/// use _core::operators::fem::{Mesh, MassBoundaryRule};
/// let x: Vec<f64> = vec![0.0, 0.3, 0.45, 0.8, 1.0];
/// let mesh = Mesh::from_nodes_1d(&x).unwrap();
/// let boundary = [true, false, false, false, true];
/// let lap = mesh.full_laplacian(Some(&boundary), MassBoundaryRule::Lump).unwrap();
/// let f: Vec<f64> = x.iter().map(|x| x * x).collect();
/// let g = lap.apply(&f).unwrap();          // exact: 2 at interior nodes
/// assert!(g[1..4].iter().all(|g| (g - 2.0).abs() < 1e-12));
/// ```
#[derive(Debug, Clone)]
pub struct FullLaplacian {
    n: usize,
    stiffness: Csr,
    mass: Csr,
    boundary: Vec<bool>,
    rule: MassBoundaryRule,
    split: Split,
    factor: Factor,
}

impl Mesh {
    /// Prepare the full-mass Laplacian; see [`FullLaplacian`].
    pub fn full_laplacian(
        &self,
        boundary: Option<&[bool]>,
        rule: MassBoundaryRule,
    ) -> Result<FullLaplacian> {
        self.full_laplacian_with(boundary, rule, MassSolver::Auto)
    }

    /// [`Mesh::full_laplacian`] with the solver of the mass system chosen explicitly.
    pub fn full_laplacian_with(
        &self,
        boundary: Option<&[bool]>,
        rule: MassBoundaryRule,
        solver: MassSolver,
    ) -> Result<FullLaplacian> {
        self.check_mask(boundary)?;
        let stiffness = self.stiffness();
        let mass = self.mass();
        let split = Split::new(self.n, boundary);
        if split.interior.is_empty() {
            return Err(Error::InvalidInput("every node is a boundary node".into()));
        }
        let m0 = self.lumped_mass();
        if let Some(&a) = split.interior.iter().find(|&&a| m0[a] <= 0.0) {
            return Err(Error::InvalidInput(format!(
                "node {a} belongs to no element, so its FEM rows are undefined; remove it or \
                 mark it as a boundary node"
            )));
        }
        // the operator's scale at a node is that of the lumped one, Λ_ab / m_a (~1/h²):
        // where it is not a finite number the mass solves return overflowed rows (at
        // 1e-160 in 1D, `L @ 1` was 1e306 instead of 0) or fail at the first product
        if let Some(&a) = split.interior.iter().find(|&&a| {
            let (_, vals) = stiffness.row(a);
            vals.iter().any(|&v| !(v / m0[a]).is_finite())
        }) {
            return Err(Error::InvalidInput(format!(
                "the fem-full Laplacian's scale at node {a} (stiffness / mass, ~1/h²) is not \
                 a finite double: the elements at node {a} are too flat (or too small) for \
                 double precision; rescale the points"
            )));
        }
        let factor = match (rule, boundary) {
            (MassBoundaryRule::Lump, Some(b)) => {
                let extra: Vec<f64> = split
                    .interior
                    .iter()
                    .map(|&a| {
                        let (cols, vals) = mass.row(a);
                        cols.iter()
                            .zip(vals)
                            .filter(|(&j, _)| b[j])
                            .map(|(_, &v)| v)
                            .sum()
                    })
                    .collect();
                let m = split.submatrix(&mass, 1.0, Some(&extra));
                Factor::new(m, true, solver, "the interior mass matrix")?
            }
            (MassBoundaryRule::Extrapolate, Some(b)) if b.iter().any(|&x| x) => {
                let w = extrapolation_weights(self, &mass, &split, b);
                let bcompact: Vec<usize> = {
                    let mut k = 0;
                    (0..self.n)
                        .map(|a| {
                            if b[a] {
                                k += 1;
                                k - 1
                            } else {
                                usize::MAX
                            }
                        })
                        .collect()
                };
                // (m_II + m_IB W) in compact indices.
                let ni = split.interior.len();
                let m = Csr::from_row_fn(ni, ni, |r, row| {
                    let (cols, vals) = mass.row(split.interior[r]);
                    for (&j, &v) in cols.iter().zip(vals) {
                        if b[j] {
                            let (wc, wv) = w.row(bcompact[j]);
                            for (&i, &wi) in wc.iter().zip(wv) {
                                row.push(i, v * wi);
                            }
                        } else {
                            row.push(split.compact[j], v);
                        }
                    }
                });
                Factor::new(m, false, solver, "the extrapolated interior mass matrix")?
            }
            _ => {
                let m = split.submatrix(&mass, 1.0, None);
                Factor::new(m, true, solver, "the interior mass matrix")?
            }
        };
        factor.verify(split.interior.len(), "the interior mass matrix")?;
        Ok(FullLaplacian {
            n: self.n,
            stiffness,
            mass,
            boundary: boundary.map_or_else(|| vec![false; self.n], <[bool]>::to_vec),
            rule,
            split,
            factor,
        })
    }

    /// The inverse (Poisson) problem: find `f` with `Λ f = M g` on the interior nodes and
    /// `f = f_boundary` on the Dirichlet nodes (document §4.2.1–4.2.2 and §5.3.1; the
    /// document writes `g = Λ⁻¹ m f` with `f` and `g` swapped, docs/definitions.md §9).
    ///
    /// Solves `(−Λ_II) f_I = −(M g)_I + Λ_IB f_B` by sparse Cholesky (`−Λ_II` is symmetric
    /// positive definite when every interior node is connected to a boundary node), with
    /// `M = m₀` ([`MassKind::Lumped`]) or the consistent `m` ([`MassKind::Full`]; then `g`
    /// at boundary nodes enters `(m g)_I` too). `g` and `f_boundary` have one entry per
    /// node; the entries of `f_boundary` at interior nodes are ignored. In 1D the lumped
    /// solution is nodally exact on quadratics and the full one on cubics, for any node
    /// set (the 1D Green's function is piecewise linear).
    pub fn poisson(
        &self,
        g: &[f64],
        boundary: &[bool],
        f_boundary: &[f64],
        mass: MassKind,
    ) -> Result<Vec<f64>> {
        let n = self.n;
        self.check_mask(Some(boundary))?;
        check_values(g, n, "g")?;
        if f_boundary.len() != n {
            return Err(Error::InvalidInput(format!(
                "f_boundary has length {}, expected one value per node ({n})",
                f_boundary.len()
            )));
        }
        if let Some(i) = (0..n).find(|&i| boundary[i] && !f_boundary[i].is_finite()) {
            return Err(Error::InvalidInput(format!(
                "f_boundary is not finite at node {i}"
            )));
        }
        if !boundary.iter().any(|&b| b) {
            return Err(Error::InvalidInput(
                "the Poisson problem needs at least one Dirichlet (boundary) node".into(),
            ));
        }
        let stiffness = self.stiffness();
        self.check_connected_to_boundary(&stiffness, boundary)?;
        let split = Split::new(n, Some(boundary));
        let mut f: Vec<f64> = (0..n)
            .map(|i| if boundary[i] { f_boundary[i] } else { 0.0 })
            .collect();
        if split.interior.is_empty() {
            return Ok(f);
        }
        let mg = match mass {
            MassKind::Lumped => self
                .lumped_mass()
                .iter()
                .zip(g)
                .map(|(m, g)| m * g)
                .collect(),
            MassKind::Full => self.mass().matvec(g),
        };
        // rhs_I = −(M g)_I + Λ_IB f_B   (f is zero on I here).
        let lf_b = stiffness.matvec(&f);
        let mut rhs: Vec<f64> = split.interior.iter().map(|&a| lf_b[a] - mg[a]).collect();
        let a_ii = split.submatrix(&stiffness, -1.0, None);
        let llt = cholesky(&a_ii, "minus the interior stiffness matrix")?;
        solve_in_place(&llt, &mut rhs);
        if rhs.iter().any(|v| !v.is_finite()) {
            return Err(Error::Singular(
                "the Poisson system produced non-finite values (singular factor)".into(),
            ));
        }
        for (k, &a) in split.interior.iter().enumerate() {
            f[a] = rhs[k];
        }
        Ok(f)
    }

    /// Every node must be reachable from a Dirichlet node along mesh edges, otherwise
    /// `Λ_II` is singular (a floating component has a free constant).
    fn check_connected_to_boundary(&self, stiffness: &Csr, boundary: &[bool]) -> Result<()> {
        let mut seen = boundary.to_vec();
        let mut stack: Vec<usize> = (0..self.n).filter(|&a| boundary[a]).collect();
        while let Some(a) = stack.pop() {
            for &b in stiffness.row(a).0 {
                if !seen[b] {
                    seen[b] = true;
                    stack.push(b);
                }
            }
        }
        match seen.iter().position(|&s| !s) {
            Some(a) => Err(Error::InvalidInput(format!(
                "node {a} is not connected to any boundary node, so the Poisson problem has no \
                 unique solution"
            ))),
            None => Ok(()),
        }
    }
}

impl FullLaplacian {
    /// Number of nodes.
    #[must_use]
    pub fn num_nodes(&self) -> usize {
        self.n
    }

    /// The stiffness matrix `Λ`.
    #[must_use]
    pub fn stiffness(&self) -> &Csr {
        &self.stiffness
    }

    /// The consistent mass matrix `m` (all nodes).
    #[must_use]
    pub fn mass(&self) -> &Csr {
        &self.mass
    }

    /// The boundary mask (all false without one).
    #[must_use]
    pub fn boundary(&self) -> &[bool] {
        &self.boundary
    }

    /// The boundary rule.
    #[must_use]
    pub fn rule(&self) -> MassBoundaryRule {
        self.rule
    }

    /// `g = m⁻¹ Λ f` on the interior nodes, closed by the boundary rule (with `g_B = 0`
    /// under [`MassBoundaryRule::Exclude`]); 0 at boundary nodes.
    pub fn apply(&self, f: &[f64]) -> Result<Vec<f64>> {
        self.solve(f, None)
    }

    /// As [`FullLaplacian::apply`], with the Laplacian on the boundary nodes known:
    /// `m_II g_I = (Λ f)_I − m_IB g_B`. `g_boundary` has one entry per node; only the
    /// boundary entries are used. Only for [`MassBoundaryRule::Exclude`].
    pub fn apply_with_boundary(&self, f: &[f64], g_boundary: &[f64]) -> Result<Vec<f64>> {
        if self.rule != MassBoundaryRule::Exclude {
            return Err(Error::InvalidInput(
                "boundary values of the Laplacian are only used by the Exclude rule".into(),
            ));
        }
        if g_boundary.len() != self.n {
            return Err(Error::InvalidInput(format!(
                "g_boundary has length {}, expected one value per node ({})",
                g_boundary.len(),
                self.n
            )));
        }
        if let Some(i) = (0..self.n).find(|&i| self.boundary[i] && !g_boundary[i].is_finite()) {
            return Err(Error::InvalidInput(format!(
                "g_boundary is not finite at node {i}"
            )));
        }
        self.solve(f, Some(g_boundary))
    }

    /// The transpose: `Lᵀ y = Λ E A⁻ᵀ R y`, where `L f = E A⁻¹ R Λ f` is [`FullLaplacian::apply`]
    /// (`R` restricts to the interior nodes, `E` extends by zeros, `A` is the interior mass
    /// system of the boundary rule, `Λ` is symmetric). `y` has one entry per node; its
    /// boundary entries are ignored, as `L` has empty boundary rows.
    ///
    /// # Errors
    /// As [`FullLaplacian::apply`].
    pub fn apply_transpose(&self, y: &[f64]) -> Result<Vec<f64>> {
        check_values(y, self.n, "y")?;
        let mut z: Vec<f64> = self.split.interior.iter().map(|&a| y[a]).collect();
        self.factor.solve_in_place(&mut z, true)?;
        if z.iter().any(|v| !v.is_finite()) {
            return Err(Error::Singular(
                "the interior mass system produced non-finite values (singular factor)".into(),
            ));
        }
        let mut full = vec![0.0; self.n];
        for (k, &a) in self.split.interior.iter().enumerate() {
            full[a] = z[k];
        }
        Ok(self.stiffness.matvec(&full))
    }

    fn solve(&self, f: &[f64], g_boundary: Option<&[f64]>) -> Result<Vec<f64>> {
        check_values(f, self.n, "f")?;
        let lf = self.stiffness.matvec(f);
        let mut rhs: Vec<f64> = self
            .split
            .interior
            .iter()
            .map(|&a| {
                let mut r = lf[a];
                if let Some(gb) = g_boundary {
                    let (cols, vals) = self.mass.row(a);
                    for (&j, &m) in cols.iter().zip(vals) {
                        if self.boundary[j] {
                            r -= m * gb[j];
                        }
                    }
                }
                r
            })
            .collect();
        self.factor.solve_in_place(&mut rhs, false)?;
        if rhs.iter().any(|v| !v.is_finite()) {
            return Err(Error::Singular(
                "the interior mass system produced non-finite values (singular factor)".into(),
            ));
        }
        let mut g = vec![0.0; self.n];
        for (k, &a) in self.split.interior.iter().enumerate() {
            g[a] = rhs[k];
        }
        Ok(g)
    }
}
