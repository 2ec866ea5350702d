//! Jacobi-preconditioned Krylov solvers for sparse systems that are well conditioned
//! after diagonal scaling — the FEM consistent mass matrix.
//!
//! For linear elements the consistent mass matrix is spectrally equivalent to its
//! diagonal, element by element, whatever the mesh: on a triangle the local mass
//! `A/12 (1 + δ_ij)` against its diagonal `A/6` has eigenvalues `1/2, 1/2, 2`, so
//! `λ(D⁻¹m) ⊂ [1/2, 2]` for the assembled matrix (Wathen 1987). Conjugate gradients
//! preconditioned by `D` therefore reduce the error by at least
//! `(√κ − 1)/(√κ + 1) = 1/3` per iteration, about 30 iterations to round-off, for any
//! number of nodes: the solve is `O(N)`, where a sparse factorisation in 2D is
//! `O(N^1.5)` (nested dissection) and was 60 s at 1e6 nodes here.
//!
//! * [`pcg`]: symmetric positive definite systems (`m_II`, the `Lump` and `Exclude` rules).
//! * [`bicgstab`]: the non-symmetric `m_II + m_IB W` of the `Extrapolate` rule, a
//!   perturbation of `m_II` in the rows next to the boundary (van der Vorst 1992, right
//!   preconditioning).
//!
//! Both stop when the true residual satisfies `‖b − A x‖₂ <= tol ‖b‖₂` and return `None`
//! when they do not get there within `max_iter` iterations (or break down), so that the
//! caller can fall back to a direct solve.

use rayon::prelude::*;

use crate::linalg::reduce::det_sum;
use crate::linalg::sparse::Csr;

/// `a · b` summed in a fixed order ([`det_sum`]): the iterates, and so the operator's
/// results, do not depend on the number of threads.
fn dot(a: &[f64], b: &[f64]) -> f64 {
    det_sum::<1>(a.len(), |i| [a[i] * b[i]])[0]
}

fn norm(a: &[f64]) -> f64 {
    dot(a, a).sqrt()
}

/// `y = A x` into a preallocated `y`.
fn matvec_into(a: &Csr, x: &[f64], y: &mut [f64]) {
    y.par_iter_mut().enumerate().for_each(|(i, yi)| {
        let (c, v) = a.row(i);
        *yi = c.iter().zip(v).map(|(&j, &w)| w * x[j]).sum();
    });
}

/// Confirm convergence with the true residual `b − A x` (the recursive one drifts):
/// `None` if `‖b − A x‖₂ <= bound`, else the true residual to continue from. `work` is
/// scratch of length `n`.
fn unconverged_residual(
    a: &Csr,
    x: &[f64],
    b: &[f64],
    bound: f64,
    work: &mut [f64],
) -> Option<Vec<f64>> {
    matvec_into(a, x, work);
    let res: Vec<f64> = b.iter().zip(work.iter()).map(|(b, w)| b - w).collect();
    (norm(&res) > bound).then_some(res)
}

/// The inverse diagonal of `a`, or `None` if a diagonal entry is not positive.
#[must_use]
pub fn inverse_diagonal(a: &Csr) -> Option<Vec<f64>> {
    (0..a.nrows)
        .into_par_iter()
        .map(|i| {
            let (c, v) = a.row(i);
            let d = c.iter().position(|&j| j == i).map_or(0.0, |k| v[k]);
            (d > 0.0).then(|| 1.0 / d)
        })
        .collect()
}

/// Conjugate gradients for a symmetric positive definite `a`, preconditioned by
/// `inv_diag = 1/diag(a)`. Returns the solution and the number of iterations.
#[must_use]
pub fn pcg(
    a: &Csr,
    inv_diag: &[f64],
    b: &[f64],
    tol: f64,
    max_iter: usize,
) -> Option<(Vec<f64>, usize)> {
    let n = b.len();
    let bn = norm(b);
    let mut x = vec![0.0; n];
    if bn == 0.0 {
        return Some((x, 0));
    }
    let mut r = b.to_vec();
    let mut z: Vec<f64> = r.iter().zip(inv_diag).map(|(r, d)| r * d).collect();
    let mut p = z.clone();
    let mut q = vec![0.0; n];
    let mut rz = dot(&r, &z);
    for it in 1..=max_iter {
        matvec_into(a, &p, &mut q);
        let pq = dot(&p, &q);
        if pq.is_nan() || pq <= 0.0 {
            return None; // not positive definite (or NaN)
        }
        let alpha = rz / pq;
        x.par_iter_mut().zip(&p).for_each(|(x, p)| *x += alpha * p);
        r.par_iter_mut().zip(&q).for_each(|(r, q)| *r -= alpha * q);
        if norm(&r) <= tol * bn {
            match unconverged_residual(a, &x, b, tol * bn, &mut q) {
                None => return Some((x, it)),
                Some(res) => r = res,
            }
        }
        z.par_iter_mut()
            .zip(&r)
            .zip(inv_diag)
            .for_each(|((z, r), d)| *z = r * d);
        let rz_new = dot(&r, &z);
        let beta = rz_new / rz;
        rz = rz_new;
        p.par_iter_mut()
            .zip(&z)
            .for_each(|(p, z)| *p = z + beta * *p);
    }
    None
}

/// BiCGSTAB for a general square `a`, right-preconditioned by `inv_diag`. Returns the
/// solution and the number of iterations.
#[must_use]
pub fn bicgstab(
    a: &Csr,
    inv_diag: &[f64],
    b: &[f64],
    tol: f64,
    max_iter: usize,
) -> Option<(Vec<f64>, usize)> {
    let n = b.len();
    let bn = norm(b);
    let mut x = vec![0.0; n];
    if bn == 0.0 {
        return Some((x, 0));
    }
    let mut r = b.to_vec();
    let r0 = r.clone();
    let (mut rho, mut alpha, mut omega) = (1.0f64, 1.0f64, 1.0f64);
    let mut v = vec![0.0; n];
    let mut p = vec![0.0; n];
    let mut y = vec![0.0; n];
    let mut s = vec![0.0; n];
    let mut z = vec![0.0; n];
    let mut t = vec![0.0; n];
    for it in 1..=max_iter {
        let rho_new = dot(&r0, &r);
        if rho_new == 0.0 || omega == 0.0 || !rho_new.is_finite() {
            return None; // breakdown
        }
        let beta = (rho_new / rho) * (alpha / omega);
        rho = rho_new;
        p.par_iter_mut()
            .zip(&r)
            .zip(&v)
            .for_each(|((p, r), v)| *p = r + beta * (*p - omega * v));
        y.par_iter_mut()
            .zip(&p)
            .zip(inv_diag)
            .for_each(|((y, p), d)| *y = p * d);
        matvec_into(a, &y, &mut v);
        let rv = dot(&r0, &v);
        if rv == 0.0 || !rv.is_finite() {
            return None;
        }
        alpha = rho / rv;
        s.par_iter_mut()
            .zip(&r)
            .zip(&v)
            .for_each(|((s, r), v)| *s = r - alpha * v);
        x.par_iter_mut().zip(&y).for_each(|(x, y)| *x += alpha * y);
        if norm(&s) <= tol * bn {
            r.copy_from_slice(&s);
        } else {
            z.par_iter_mut()
                .zip(&s)
                .zip(inv_diag)
                .for_each(|((z, s), d)| *z = s * d);
            matvec_into(a, &z, &mut t);
            let tt = dot(&t, &t);
            if tt == 0.0 || !tt.is_finite() {
                return None;
            }
            omega = dot(&t, &s) / tt;
            x.par_iter_mut().zip(&z).for_each(|(x, z)| *x += omega * z);
            r.par_iter_mut()
                .zip(&s)
                .zip(&t)
                .for_each(|((r, s), t)| *r = s - omega * t);
        }
        if norm(&r) <= tol * bn {
            match unconverged_residual(a, &x, b, tol * bn, &mut t) {
                None => return Some((x, it)),
                Some(res) => r = res,
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A random sparse system `A = D + S` with `D` dominant, `S` symmetric or not.
    fn system(n: usize, symmetric: bool) -> (Csr, Vec<f64>, Vec<f64>) {
        let mut s: u64 = 99;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut trip = Vec::new();
        for i in 0..n {
            trip.push((i, i, 4.0 + rnd()));
            for _ in 0..3 {
                let j = (rnd() * n as f64) as usize % n;
                let v = rnd() - 0.5;
                trip.push((i, j, v));
                if symmetric {
                    trip.push((j, i, v));
                } else {
                    trip.push((j, i, rnd() - 0.5));
                }
            }
        }
        let a = Csr::from_triplets(n, n, &trip);
        let x: Vec<f64> = (0..n).map(|_| rnd() - 0.5).collect();
        let b = a.matvec(&x);
        (a, x, b)
    }

    fn max_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn pcg_solves_a_symmetric_positive_definite_system() {
        let (a, x, b) = system(500, true);
        let d = inverse_diagonal(&a).unwrap();
        let (got, it) = pcg(&a, &d, &b, 1e-14, 200).unwrap();
        assert!(it < 100);
        assert!(max_diff(&got, &x) < 1e-12);
    }

    #[test]
    fn solutions_do_not_depend_on_the_thread_count() {
        // several chunks of the fixed-order sums: the same bits on 1, 2 and 3 threads
        for symmetric in [true, false] {
            let (a, _, b) = system(20_000, symmetric);
            let d = inverse_diagonal(&a).unwrap();
            let solve = |threads: usize| {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .unwrap();
                pool.install(|| {
                    if symmetric {
                        pcg(&a, &d, &b, 1e-14, 200).unwrap()
                    } else {
                        bicgstab(&a, &d, &b, 1e-14, 200).unwrap()
                    }
                })
            };
            let one = solve(1);
            for threads in [2, 3] {
                let other = solve(threads);
                assert_eq!(one.1, other.1, "iterations, {threads} threads");
                assert!(
                    one.0
                        .iter()
                        .zip(&other.0)
                        .all(|(x, y)| x.to_bits() == y.to_bits()),
                    "symmetric {symmetric}: {threads} threads differ from 1"
                );
            }
        }
    }

    #[test]
    fn bicgstab_solves_a_non_symmetric_system() {
        let (a, x, b) = system(500, false);
        let d = inverse_diagonal(&a).unwrap();
        let (got, it) = bicgstab(&a, &d, &b, 1e-14, 200).unwrap();
        assert!(it < 100);
        assert!(max_diff(&got, &x) < 1e-12);
    }

    #[test]
    fn failures_are_reported_not_hidden() {
        let (a, _, b) = system(200, true);
        let d = inverse_diagonal(&a).unwrap();
        assert!(pcg(&a, &d, &b, 1e-14, 2).is_none());
        assert!(bicgstab(&a, &d, &b, 1e-14, 1).is_none());
        // an indefinite matrix: −A
        let neg = Csr {
            data: a.data.iter().map(|v| -v).collect(),
            ..a.clone()
        };
        assert!(inverse_diagonal(&neg).is_none());
        let ones = vec![1.0; 200];
        assert!(pcg(&neg, &ones, &b, 1e-14, 50).is_none());
        // zero right-hand side
        assert_eq!(
            pcg(&a, &d, &[0.0; 200], 1e-14, 5).unwrap().0,
            vec![0.0; 200]
        );
    }
}
