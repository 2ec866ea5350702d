//! The SPH operators on a [`Sph`] set-up (rows in the set-up's internal labels,
//! relabelled to the caller's on the way out): gradient (eq. 4.17 and the difference
//! form), divergence (eq. 4.7 with the SPH volumes) and the Laplacians (eqs. 5.4, 5.5).

use super::{pair, GradientForm, LaplacianForm, Sph};
use crate::linalg::sparse::{fill_rows, Csr};
use crate::Result;

impl<const D: usize> Sph<D> {
    /// Build one operator row by row; `term(a, b, dx, r, h_ab)` is called for each
    /// neighbour `b != a` and returns `(off-diagonal entry, diagonal contribution)`.
    fn assemble(
        &self,
        empty: Option<&[bool]>,
        term: impl Fn(usize, usize, &[f64; D], f64, f64) -> (f64, f64) + Sync,
    ) -> Csr {
        // the neighbour pattern (with `a` itself) is the operator's pattern
        let data = fill_rows(&self.nb_ptr, &self.nb_idx, |a, cols, vals| {
            let (mut diag, mut at) = (0.0, 0);
            for (k, &b) in cols.iter().enumerate() {
                if b == a {
                    at = k;
                    continue;
                }
                let (dx, r, hab) = pair(&self.points[a], &self.points[b], self.h[a], self.h[b]);
                let (off, d) = term(a, b, &dx, r, hab);
                vals[k] = off;
                diag += d;
            }
            vals[at] = diag;
        });
        self.to_user(&data, empty)
    }

    /// Gradient operators `[G_x, G_y, …]`: `(∇f)_i ≈ G_i f`.
    ///
    /// # Errors
    /// [`crate::Error::InvalidInput`] if `empty` (rows left empty) does not have one entry
    /// per particle.
    pub fn gradient(&self, form: GradientForm, empty: Option<&[bool]>) -> Result<[Csr; D]> {
        self.check_empty(empty)?;
        let (k, v) = (self.kernel, &self.volume);
        Ok(std::array::from_fn(|i| match form {
            // eq. 4.17: off-diagonal V_b²/V_a F (x_a−x_b)_i, diagonal V_a Σ F (x_a−x_b)_i
            GradientForm::Symmetric => self.assemble(empty, |a, b, dx, r, hab| {
                let g = k.f(r, hab, D) * dx[i];
                (v[b] * v[b] / v[a] * g, v[a] * g)
            }),
            // Σ V_b (f_b − f_a) F (x_a−x_b)_i
            GradientForm::Difference => self.assemble(empty, |_, b, dx, r, hab| {
                let g = v[b] * k.f(r, hab, D) * dx[i];
                (g, -g)
            }),
        }))
    }

    /// Divergence operators `[D_x, D_y, …]`: `∇·v ≈ Σ_i D_i v_i`, with
    /// `(∇·v)_a = −V_a Σ_b ∇_a W_ab · (v_a − v_b)` (eq. 4.7; see the module docs on eq. 4.16).
    ///
    /// # Errors
    /// As [`Sph::gradient`].
    pub fn divergence(&self, empty: Option<&[bool]>) -> Result<[Csr; D]> {
        self.check_empty(empty)?;
        let (k, v) = (self.kernel, &self.volume);
        Ok(std::array::from_fn(|i| {
            self.assemble(empty, |a, _, dx, r, hab| {
                let g = v[a] * k.f(r, hab, D) * dx[i];
                (g, -g)
            })
        }))
    }

    /// Laplacian operator.
    ///
    /// # Errors
    /// As [`Sph::gradient`].
    pub fn laplacian(&self, form: LaplacianForm, empty: Option<&[bool]>) -> Result<Csr> {
        self.check_empty(empty)?;
        let (k, v) = (self.kernel, &self.volume);
        Ok(match form {
            // 2 Σ V_b (f_a − f_b) F_ab
            LaplacianForm::Brookshaw => self.assemble(empty, |_, b, _, r, hab| {
                let c = 2.0 * v[b] * k.f(r, hab, D);
                (-c, c)
            }),
            // Σ_b V_b f_b ∇²W_ab, b = a included
            LaplacianForm::Direct => {
                let data = fill_rows(&self.nb_ptr, &self.nb_idx, |a, cols, vals| {
                    for (val, &b) in vals.iter_mut().zip(cols) {
                        let (_, r, hab) =
                            pair(&self.points[a], &self.points[b], self.h[a], self.h[b]);
                        *val = v[b] * k.laplacian(r, hab, D);
                    }
                });
                self.to_user(&data, empty)
            }
        })
    }
}
