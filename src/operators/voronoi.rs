//! Voronoi-particle operators (Serrano & Español; document §5.1, docs/definitions.md §3 item 2), built
//! from the dual of [`crate::geometry::voronoi`] as sparse matrices acting on nodal values.
//!
//! With `A_ab`, `u_ab`, `r_ab`, `c_ab`, `V_a` as in [`crate::geometry::voronoi`] (the document's
//! `R_ij` is `r_ab`, docs/definitions.md §9):
//!
//! * **Divergence**, eq. 5.1:
//!   `(∇·v)_a = (1/V_a) Σ_{b≠a} A_ab [u_ab/2 − c_ab/r_ab] · (v_b − v_a)`.
//!   The bracket is `∂V_a/∂r_b / A_ab`, so this is eq. 4.7 with the constant part removed.
//! * **Gradient**, eq. 5.2, in difference form:
//!   `(∇p)_a = (1/V_a) Σ_{b≠a} A_ab [u_ab/2 + c_ab/r_ab] (p_b − p_a)`.
//!   Subtracting `p_a Σ_b A_ab u_ab` from the printed eq. 5.2 gives this form. For a cell closed by its
//!   faces that sum is zero (Gauss), so the two forms are identical. For a box-clipped cell
//!   the missing wall faces break `Σ_b A_ab u_ab = 0`, and the printed form would not
//!   annihilate constants. The difference form is eq. 5.2 with the wall pieces included,
//!   carrying the value `p_a`. The bracket is `−∂V_b/∂r_a / A_ab` (eq. 4.15).
//!   The gradient is exact for linear fields on every cell closed by its faces. For
//!   `p_b − p_a = r_ab g·u_ab`, `Σ_b A_ab (x̄_ab − r_a)(u_ab·g) = ∫_∂cell (x − r_a)(n·g) = V_a g`.
//!   The divergence has no such identity (`Σ_b A_ab r_ab u_ab ⊗ u_ab ≠ 2 V_a I` on
//!   disordered cells), which is why it does not converge on random points (document §5.2).
//! * **div∘grad** (`voronoi-divgrad`): `Dx Gx + Dy Gy` by sparse products.
//! * **Covolume Laplacian** (document §5.3.3 with the sign fixed, docs/definitions.md §9):
//!   `(∇²f)_a = (1/V_a) Σ_b (A_ab/r_ab)(f_b − f_a)`. It is zero on linear functions at
//!   closed cells (`Σ_b A_ab u_ab = 0`), and exact on quadratics on a regular grid.
//!
//! In the periodic closure translation invariance gives `Σ_b ∂V_a/∂r_b = 0`, and then
//! `V D = −(V G)ᵀ` exactly (componentwise, `V = diag(V_a)`). The divergence and gradient are
//! negative adjoints in the `V`-weighted inner product, the discrete integration by parts.
//!
//! Faces of zero length contribute nothing and are not stored. All operators of one dual
//! share one sparsity pattern (row `a`: `a` and its face neighbours), filled in parallel.

use crate::error::Result;
use crate::geometry::voronoi::stencil::Stencil;
use crate::geometry::voronoi::{Dual, FaceView};
use crate::linalg::sparse::Csr;
use crate::particles::ParticleSet;

/// `[x, y]` operators whose row `a` is `(1/V_a) Σ_b w_b (f_b − f_a)`, where
/// `weight(face, comp)` gives `w_b` for one face seen from `a`.
fn difference_pair<W>(st: &Stencil, dual: &Dual, weight: W) -> [Csr; 2]
where
    W: Fn(&FaceView, usize) -> f64 + Sync,
{
    let w = &weight;
    [0, 1].map(|k| st.difference(dual, |a, f| w(f, k) / dual.areas[a]))
}

fn gradient_on(st: &Stencil, dual: &Dual) -> [Csr; 2] {
    difference_pair(st, dual, |f, k| f.length * (0.5 * f.u[k] + f.c[k] / f.r))
}

fn divergence_on(st: &Stencil, dual: &Dual) -> [Csr; 2] {
    difference_pair(st, dual, |f, k| f.length * (0.5 * f.u[k] - f.c[k] / f.r))
}

/// Gradient operators `[Gx, Gy]` (eq. 5.2, difference form): `∇p ≈ (Gx p, Gy p)`.
#[must_use]
pub fn gradient(dual: &Dual) -> [Csr; 2] {
    gradient_on(&Stencil::new(dual), dual)
}

/// Divergence operators `[Dx, Dy]` (eq. 5.1): `∇·v ≈ Dx vx + Dy vy`.
#[must_use]
pub fn divergence(dual: &Dual) -> [Csr; 2] {
    divergence_on(&Stencil::new(dual), dual)
}

/// The div∘grad Laplacian `Dx Gx + Dy Gy` (`voronoi-divgrad`).
#[must_use]
pub fn divgrad(dual: &Dual) -> Csr {
    let st = Stencil::new(dual);
    let [gx, gy] = gradient_on(&st, dual);
    let [dx, dy] = divergence_on(&st, dual);
    Csr::sum_of_products(&[(&dx, &gx), (&dy, &gy)])
}

/// The covolume Laplacian `(1/V_a) Σ_b (A_ab/r_ab)(f_b − f_a)` (docs/definitions.md §3 item 2, §9 sign).
#[must_use]
pub fn covolume_laplacian(dual: &Dual) -> Csr {
    // divided in two steps: A_ab/r_ab is scale-free (no overflow for any points the dual
    // accepts), while the product r_ab V_a underflows for cells near 1e-110 whose
    // weights are still far inside the double range
    Stencil::new(dual).difference(dual, |a, f| f.length / f.r / dual.areas[a])
}

/// Which Voronoi operator to build ([`from_particles`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Which {
    /// [`gradient`].
    Gradient,
    /// [`divergence`].
    Divergence,
    /// [`divgrad`].
    Divgrad,
    /// [`covolume_laplacian`].
    Covolume,
}

impl Which {
    /// Parse `"gradient"`, `"divergence"`, `"divgrad"` or `"covolume"`.
    ///
    /// # Errors
    /// [`crate::Error::InvalidInput`] for any other name.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "gradient" => Ok(Self::Gradient),
            "divergence" => Ok(Self::Divergence),
            "divgrad" => Ok(Self::Divgrad),
            "covolume" => Ok(Self::Covolume),
            _ => Err(crate::Error::InvalidInput(format!(
                "unknown Voronoi operator {name:?}; expected \"gradient\", \"divergence\", \
                 \"divgrad\" or \"covolume\""
            ))),
        }
    }
}

/// The Voronoi operators of a particle set in the caller's labels, with the rows where
/// `empty[a]` is true left empty (boundary particles: neighbours, but nothing is
/// evaluated on them). The set's cells are closed by its domain (box or periodic); they
/// are built once on the set's internal labels along the Hilbert curve (cache locality,
/// see [`crate::particles::relabel`]; at 1e6 random points this halves the time of
/// `divgrad`) and shared by every operator of the set.
///
/// # Errors
/// As [`ParticleSet::curve_dual`]; [`crate::Error::InvalidInput`] if `empty` does not have
/// one entry per particle.
pub fn from_particles(
    set: &ParticleSet<2>,
    which: Which,
    empty: Option<&[bool]>,
) -> Result<Vec<Csr>> {
    if let Some(e) = empty {
        if e.len() != set.len() {
            return Err(crate::Error::InvalidInput(format!(
                "boundary mask has length {}, expected one entry per particle ({})",
                e.len(),
                set.len()
            )));
        }
    }
    let dual = set.curve_dual()?;
    let relabel = set.curve();
    let mats: Vec<Csr> = match which {
        Which::Gradient => gradient(dual).into(),
        Which::Divergence => divergence(dual).into(),
        Which::Divgrad => vec![divgrad(dual)],
        Which::Covolume => vec![covolume_laplacian(dual)],
    };
    Ok(mats
        .into_iter()
        .map(|a| relabel.parts_to_user(&a.indptr, &a.indices, &a.data, empty))
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::voronoi::tests::{
        brute_delaunay, grid, lattice_extension_triangles, random_points, SEED,
    };
    use crate::geometry::voronoi::{periodic_extension, Rect};

    fn box_random(n: usize, seed: u64) -> (Vec<[f64; 2]>, Dual) {
        let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
        let pts = random_points(n, seed, rect);
        let tri = brute_delaunay(&pts, None);
        let d = Dual::from_box(&pts, &tri, rect).unwrap();
        (pts, d)
    }

    fn periodic_random(n: usize, seed: u64) -> (Vec<[f64; 2]>, Dual) {
        let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
        let pts = random_points(n, seed, rect);
        let ext = periodic_extension(&pts, rect, 0.6).unwrap();
        let tri = brute_delaunay(&ext.points, Some(n));
        (pts, Dual::from_periodic(&ext, &tri).unwrap())
    }

    /// Cells closed by their faces (no wall piece).
    fn closed(d: &Dual, a: usize) -> bool {
        d.wall_vectors[a] == [0.0, 0.0]
    }

    fn col(pts: &[[f64; 2]], f: impl Fn([f64; 2]) -> f64) -> Vec<f64> {
        pts.iter().map(|&p| f(p)).collect()
    }

    #[test]
    fn gradient_and_divergence_annihilate_constants_everywhere() {
        for (_, d) in [box_random(35, SEED + 10), periodic_random(14, SEED + 11)] {
            let one = vec![1.0; d.n];
            for m in gradient(&d).iter().chain(&divergence(&d)) {
                assert!(
                    m.matvec(&one).iter().all(|v| v.abs() <= 1e-12),
                    "constant not annihilated"
                );
            }
            assert!(covolume_laplacian(&d)
                .matvec(&one)
                .iter()
                .all(|v| v.abs() <= 1e-12));
        }
    }

    #[test]
    fn printed_eq_5_2_equals_difference_form_on_closed_cells() {
        // eq. 5.2 as printed: (1/V_a) Σ A [u/2 (p_a + p_b) − c/r (p_a − p_b)]
        let (pts, d) = box_random(35, SEED + 12);
        let p = col(&pts, |x| (3.0 * x[0]).sin() + x[1] * x[1]);
        let g = gradient(&d);
        let gp = [g[0].matvec(&p), g[1].matvec(&p)];
        for a in (0..d.n).filter(|&a| closed(&d, a)) {
            let mut s = [0.0; 2];
            for f in d.faces_of(a) {
                for k in 0..2 {
                    s[k] += f.length
                        * (0.5 * f.u[k] * (p[a] + p[f.b]) - f.c[k] / f.r * (p[a] - p[f.b]));
                }
            }
            for k in 0..2 {
                assert!((s[k] / d.areas[a] - gp[k][a]).abs() <= 1e-12 * (1.0 + gp[k][a].abs()));
            }
        }
    }

    #[test]
    fn gradient_exact_on_linear_fields_at_closed_cells_of_a_random_cloud() {
        let (pts, d) = box_random(40, SEED + 13);
        let (gx, gy) = (0.7, -1.3);
        let p = col(&pts, |x| 2.0 + gx * x[0] + gy * x[1]);
        let g = gradient(&d);
        let (px, py) = (g[0].matvec(&p), g[1].matvec(&p));
        let inner: Vec<usize> = (0..d.n).filter(|&a| closed(&d, a)).collect();
        assert!(inner.len() >= 10);
        for a in inner {
            assert!(
                (px[a] - gx).abs() <= 1e-12 && (py[a] - gy).abs() <= 1e-12,
                "cell {a}: ({}, {})",
                px[a],
                py[a]
            );
        }
    }

    #[test]
    fn regular_periodic_grid_gradient_divergence_exact_on_linear_fields() {
        let (nx, h) = (8usize, 0.125);
        let (pts, _) = grid(nx, nx, h, 0.5 * h, 0.5 * h);
        let rect = Rect::new(0.0, 0.0, 1.0, 1.0);
        let ext = periodic_extension(&pts, rect, 0.5).unwrap();
        let tri = lattice_extension_triangles(&ext, h, 0.5 * h, 0.5 * h);
        let d = Dual::from_periodic(&ext, &tri).unwrap();
        // rows whose neighbours do not wrap around the period: linear fields are exact
        let inner: Vec<usize> = (0..d.n)
            .filter(|&a| {
                d.faces_of(a).all(|f| {
                    let (p, q) = (pts[a], pts[f.b]);
                    ((q[0] - p[0]) - f.r * f.u[0]).abs() < 1e-12
                        && ((q[1] - p[1]) - f.r * f.u[1]).abs() < 1e-12
                })
            })
            .collect();
        assert_eq!(inner.len(), (nx - 2) * (nx - 2));
        let g = gradient(&d);
        let dv = divergence(&d);
        let p = col(&pts, |x| 0.5 - 2.0 * x[0] + 3.0 * x[1]);
        let (px, py) = (g[0].matvec(&p), g[1].matvec(&p));
        // v = (x + 2y, 4x − y): divergence 1 − 1 = 0; v = (x, y): divergence 2
        let vx = col(&pts, |x| x[0] + 2.0 * x[1]);
        let vy = col(&pts, |x| 4.0 * x[0] - x[1]);
        let div0: Vec<f64> = dv[0]
            .matvec(&vx)
            .iter()
            .zip(dv[1].matvec(&vy))
            .map(|(a, b)| a + b)
            .collect();
        let ex = col(&pts, |x| x[0]);
        let ey = col(&pts, |x| x[1]);
        let div2: Vec<f64> = dv[0]
            .matvec(&ex)
            .iter()
            .zip(dv[1].matvec(&ey))
            .map(|(a, b)| a + b)
            .collect();
        for &a in &inner {
            assert!((px[a] + 2.0).abs() <= 1e-12 && (py[a] - 3.0).abs() <= 1e-12);
            assert!(div0[a].abs() <= 1e-12 && (div2[a] - 2.0).abs() <= 1e-12);
        }
        // and on the whole grid (wrapping rows included) the discrete integration by parts
        adjoint_identity(&d);
    }

    /// `V D + (V G)ᵀ = 0` componentwise (periodic closure).
    fn adjoint_identity(d: &Dual) {
        let g = gradient(d);
        let dv = divergence(d);
        let n = d.n;
        for k in 0..2 {
            let mut vd = dv[k].clone();
            vd.scale_rows(&d.areas);
            let mut vg = g[k].clone();
            vg.scale_rows(&d.areas);
            let s = vd.add(1.0, &vg.transpose(), 1.0).to_dense();
            let scale = vd.data.iter().fold(0.0f64, |m, x| m.max(x.abs()));
            assert!(
                s.iter().all(|x| x.abs() <= 1e-13 * scale),
                "V D ≠ −(V G)ᵀ (n = {n})"
            );
        }
    }

    #[test]
    fn periodic_random_divergence_is_minus_adjoint_of_gradient() {
        let (_, d) = periodic_random(14, SEED + 14);
        adjoint_identity(&d);
    }

    #[test]
    fn covolume_zero_on_linear_at_closed_cells_and_exact_on_quadratics_on_a_grid() {
        let (pts, d) = box_random(40, SEED + 15);
        let l = covolume_laplacian(&d);
        let f = col(&pts, |x| 1.0 + 2.0 * x[0] - 0.5 * x[1]);
        let lf = l.matvec(&f);
        for a in (0..d.n).filter(|&a| closed(&d, a)) {
            assert!(lf[a].abs() <= 1e-11, "cell {a}: {}", lf[a]);
        }
        // regular grid in a box: interior points, quadratics exact
        let (nx, h) = (10usize, 0.1);
        let (pts, tri) = grid(nx, nx, h, 0.05, 0.05);
        let d = Dual::from_box(&pts, &tri, Rect::new(0.0, 0.0, 1.0, 1.0)).unwrap();
        let l = covolume_laplacian(&d);
        for (q, lap) in [
            (
                Box::new(|x: [f64; 2]| x[0] * x[0]) as Box<dyn Fn([f64; 2]) -> f64>,
                2.0,
            ),
            (Box::new(|x: [f64; 2]| x[0] * x[1]), 0.0),
            (
                Box::new(|x: [f64; 2]| 3.0 * x[1] * x[1] - x[0] * x[0] + x[0]),
                4.0,
            ),
        ] {
            let lf = l.matvec(&col(&pts, &q));
            for a in (0..d.n).filter(|&a| closed(&d, a)) {
                assert!(
                    (lf[a] - lap).abs() <= 1e-10,
                    "grid cell {a}: {} vs {lap}",
                    lf[a]
                );
            }
        }
        assert_eq!(
            (0..d.n).filter(|&a| closed(&d, a)).count(),
            (nx - 2) * (nx - 2)
        );
    }

    #[test]
    fn divgrad_equals_the_matrix_product() {
        let (_, d) = box_random(30, SEED + 16);
        let n = d.n;
        let l = divgrad(&d).to_dense();
        let g = gradient(&d).map(|m| m.to_dense());
        let dv = divergence(&d).map(|m| m.to_dense());
        for i in 0..n {
            for j in 0..n {
                let e: f64 = (0..2)
                    .map(|k| {
                        (0..n)
                            .map(|m| dv[k][i * n + m] * g[k][m * n + j])
                            .sum::<f64>()
                    })
                    .sum();
                assert!((l[i * n + j] - e).abs() <= 1e-12 * (1.0 + e.abs()));
            }
        }
        // and it annihilates constants (both factors do)
        assert!(divgrad(&d)
            .matvec(&vec![1.0; n])
            .iter()
            .all(|v| v.abs() <= 1e-9));
    }

    #[test]
    fn divergence_rows_are_volume_gradient_over_volume() {
        let (_, d) = box_random(30, SEED + 17);
        let vg = d.volume_gradient();
        let dv = divergence(&d);
        for k in 0..2 {
            let (a, b) = (vg[k].to_dense(), dv[k].to_dense());
            for i in 0..d.n {
                for j in (0..d.n).filter(|&j| j != i) {
                    assert!(
                        (a[i * d.n + j] / d.areas[i] - b[i * d.n + j]).abs()
                            <= 1e-12 * (1.0 + b[i * d.n + j].abs())
                    );
                }
            }
        }
    }
}
