//! Kernels against quadrature and finite differences; operators against an O(n²) oracle
//! written from the formulas, and against lattice sums on regular grids.

use super::*;
use rand::rngs::SmallRng;
use rand::{Rng, SeedableRng};

const SEED: u64 = 0x05ee_d5b4;
const KERNELS: [Kernel; 3] = [Kernel::Gaussian, Kernel::CubicSpline, Kernel::WendlandC2];

/// Composite Simpson on [a, b] with `m` (even) panels.
fn simpson(f: impl Fn(f64) -> f64, a: f64, b: f64, m: usize) -> f64 {
    let hh = (b - a) / m as f64;
    let mut s = f(a) + f(b);
    for i in 1..m {
        s += f(a + i as f64 * hh) * if i % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * hh / 3.0
}

#[test]
fn kernels_integrate_to_one() {
    use std::f64::consts::PI;
    let h = 0.7;
    for k in KERNELS {
        for dim in 1..=3 {
            // radial measure of R^d; pieces split at the cubic spline's breakpoint q = 1
            let measure = |r: f64| match dim {
                1 => 2.0,
                2 => 2.0 * PI * r,
                _ => 4.0 * PI * r * r,
            };
            let g = |r: f64| k.w(r, h, dim) * measure(r);
            let s = k.support() * h;
            // the profile is zero at q >= support: integrate up to just below it
            let top = s * (1.0 - 1e-15);
            let total = simpson(g, 0.0, h, 20_000) + simpson(g, h, top, 40_000);
            assert!((total - 1.0).abs() < 1e-10, "{k:?} d={dim}: {total}");
        }
    }
}

#[test]
fn derivatives_match_finite_differences() {
    let h = 0.37;
    for k in KERNELS {
        for dim in 1..=3 {
            for i in 1..60 {
                let q = 0.05 * i as f64;
                // stay away from the breakpoints q = 1 (cubic), 2 and 3 (support)
                if (q - 1.0).abs() < 0.02 || (q - 2.0).abs() < 0.02 || q >= k.support() - 0.02 {
                    continue;
                }
                let r = q * h;
                let d = 1e-5 * h;
                let scale = k.w(0.0, h, dim);
                let fd1 = (k.w(r + d, h, dim) - k.w(r - d, h, dim)) / (2.0 * d);
                let dw = k.dw_dr(r, h, dim);
                assert!(
                    (fd1 - dw).abs() < 1e-7 * scale / h,
                    "{k:?} d={dim} q={q}: {fd1} vs {dw}"
                );
                let fd2 = (k.dw_dr(r + d, h, dim) - k.dw_dr(r - d, h, dim)) / (2.0 * d);
                let d2 = k.d2w_dr2(r, h, dim);
                assert!(
                    (fd2 - d2).abs() < 1e-7 * scale / (h * h),
                    "{k:?} d={dim} q={q}"
                );
                let f = k.f(r, h, dim);
                assert!(
                    (f - dw / r).abs() <= 1e-13 * scale / (h * h),
                    "{k:?} F at q={q}"
                );
                let lap = k.laplacian(r, h, dim);
                let want = d2 + (dim as f64 - 1.0) * dw / r;
                assert!(
                    (lap - want).abs() <= 1e-12 * scale / (h * h),
                    "{k:?} lap at q={q}"
                );
            }
            // F(0) is the limit W''(0); zero beyond the support
            assert!(
                (k.f(0.0, h, dim) - k.d2w_dr2(0.0, h, dim)).abs()
                    <= 1e-14 * k.w(0.0, h, dim) / (h * h)
            );
            let far = k.support() * h * 1.01;
            assert_eq!(
                (k.w(far, h, dim), k.dw_dr(far, h, dim), k.f(far, h, dim)),
                (0.0, 0.0, 0.0)
            );
        }
    }
    assert!(Kernel::from_name("Wendland").is_ok());
    assert_eq!(
        Kernel::from_name("cubic-spline").unwrap(),
        Kernel::CubicSpline
    );
    assert!(matches!(
        Kernel::from_name("quartic"),
        Err(Error::InvalidInput(_))
    ));
}

/// The operators written directly from the formulas, dense and O(n²), neighbours found by
/// scanning every pair against `support · h_ab`.
struct Dense {
    v: Vec<f64>,
    grad_sym: Vec<Vec<f64>>,
    grad_diff: Vec<Vec<f64>>,
    div: Vec<Vec<f64>>,
    brook: Vec<f64>,
    direct: Vec<f64>,
}

fn dense_oracle<const D: usize>(p: &[[f64; D]], h: &[f64], k: Kernel) -> Dense {
    let n = p.len();
    let s = k.support();
    let geo = |a: usize, b: usize| {
        let dx: [f64; D] = std::array::from_fn(|i| p[a][i] - p[b][i]);
        let r = dx.iter().map(|x| x * x).sum::<f64>().sqrt();
        (dx, r, 0.5 * (h[a] + h[b]))
    };
    let inside = |r: f64, hab: f64| r < s * hab;
    let v: Vec<f64> = (0..n)
        .map(|a| {
            1.0 / (0..n)
                .map(|b| {
                    let (_, r, hab) = geo(a, b);
                    if inside(r, hab) {
                        k.w(r, hab, D)
                    } else {
                        0.0
                    }
                })
                .sum::<f64>()
        })
        .collect();
    let mut grad_sym = vec![vec![0.0; n * n]; D];
    let mut grad_diff = vec![vec![0.0; n * n]; D];
    let mut div = vec![vec![0.0; n * n]; D];
    let mut brook = vec![0.0; n * n];
    let mut direct = vec![0.0; n * n];
    for a in 0..n {
        for b in 0..n {
            let (dx, r, hab) = geo(a, b);
            if !inside(r, hab) {
                continue;
            }
            direct[a * n + b] += v[b] * k.laplacian(r, hab, D);
            if a == b {
                continue;
            }
            let f = k.f(r, hab, D);
            for i in 0..D {
                let gw = f * dx[i]; // ∇_a W_ab
                                    // eq. 4.17: (1/V_a)(V_a² p_a + V_b² p_b) ∇_a W_ab
                grad_sym[i][a * n + a] += v[a] * gw;
                grad_sym[i][a * n + b] += v[b] * v[b] / v[a] * gw;
                // Σ V_b (f_b − f_a) ∇_a W_ab
                grad_diff[i][a * n + b] += v[b] * gw;
                grad_diff[i][a * n + a] -= v[b] * gw;
                // −V_a Σ ∇_a W_ab · (v_a − v_b)
                div[i][a * n + a] -= v[a] * gw;
                div[i][a * n + b] += v[a] * gw;
            }
            // 2 Σ V_b (f_a − f_b) F_ab
            brook[a * n + a] += 2.0 * v[b] * f;
            brook[a * n + b] -= 2.0 * v[b] * f;
        }
    }
    Dense {
        v,
        grad_sym,
        grad_diff,
        div,
        brook,
        direct,
    }
}

fn assert_dense_eq(got: &Csr, want: &[f64], what: &str) {
    let g = got.to_dense();
    let scale = want.iter().fold(0.0f64, |m, x| m.max(x.abs()));
    for (t, (x, y)) in g.iter().zip(want).enumerate() {
        assert!(
            (x - y).abs() <= 1e-12 * scale,
            "{what}: entry {t}: {x} vs {y}"
        );
    }
}

fn oracle_suite<const D: usize>(n: usize, seed: u64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let pts: Vec<[f64; D]> = (0..n)
        .map(|_| std::array::from_fn(|_| rng.random::<f64>()))
        .collect();
    for k in KERNELS {
        for smoothing in [
            Smoothing::Adaptive {
                eta: 1.3,
                k: 2 * D + 2,
            },
            Smoothing::Fixed(0.11),
        ] {
            let sph = Sph::new(&pts, k, smoothing).unwrap();
            let d = dense_oracle(&pts, &sph.h(), k);
            let vol = sph.volumes();
            for a in 0..n {
                assert!((vol[a] - d.v[a]).abs() <= 1e-13 * d.v[a], "{k:?} V[{a}]");
                let nb = sph.neighbours(a);
                assert!(nb.windows(2).all(|w| w[0] < w[1]) && nb.contains(&a));
            }
            let gs = sph.gradient(GradientForm::Symmetric, None).unwrap();
            let gd = sph.gradient(GradientForm::Difference, None).unwrap();
            let dv = sph.divergence(None).unwrap();
            for i in 0..D {
                assert_dense_eq(&gs[i], &d.grad_sym[i], "gradient eq. 4.17");
                assert_dense_eq(&gd[i], &d.grad_diff[i], "gradient, difference");
                assert_dense_eq(&dv[i], &d.div[i], "divergence");
            }
            assert_dense_eq(
                &sph.laplacian(LaplacianForm::Brookshaw, None).unwrap(),
                &d.brook,
                "Brookshaw",
            );
            assert_dense_eq(
                &sph.laplacian(LaplacianForm::Direct, None).unwrap(),
                &d.direct,
                "direct",
            );
        }
    }
}

#[test]
fn operators_match_dense_oracle_1d() {
    oracle_suite::<1>(120, SEED);
}

#[test]
fn operators_match_dense_oracle_2d() {
    oracle_suite::<2>(220, SEED + 1);
}

#[test]
fn constants_are_annihilated_on_random_clouds() {
    let mut rng = SmallRng::seed_from_u64(SEED + 2);
    let pts: Vec<[f64; 2]> = (0..3000).map(|_| [rng.random(), rng.random()]).collect();
    let one = vec![1.0; pts.len()];
    for k in KERNELS {
        let sph = Sph::new(&pts, k, Smoothing::Adaptive { eta: 1.3, k: 6 }).unwrap();
        let mut ops: Vec<Csr> = sph.gradient(GradientForm::Difference, None).unwrap().into();
        ops.extend(sph.divergence(None).unwrap());
        ops.push(sph.laplacian(LaplacianForm::Brookshaw, None).unwrap());
        for op in &ops {
            let y = op.matvec(&one);
            for a in 0..pts.len() {
                let (_, vals) = op.row(a);
                let scale: f64 = vals.iter().map(|x| x.abs()).sum();
                assert!(
                    y[a].abs() <= 1e-14 * scale,
                    "{k:?}: row {a}: {} (scale {scale})",
                    y[a]
                );
            }
        }
        // Brookshaw: positive off-diagonals, non-positive diagonal (F < 0)
        let l = sph.laplacian(LaplacianForm::Brookshaw, None).unwrap();
        for a in 0..pts.len() {
            let (c, v) = l.row(a);
            for (&b, &x) in c.iter().zip(v) {
                assert!(if b == a { x <= 0.0 } else { x >= 0.0 });
            }
        }
    }
}

/// Lattice sums of a kernel at spacing `dx`: `(Σ W, −Σ F x², Σ ∇²W, Σ ∇²W x²)` over the
/// infinite lattice (offsets beyond the support contribute zero).
fn lattice_sums<const D: usize>(k: Kernel, h: f64, dx: f64) -> (f64, f64, f64, f64) {
    let m = (k.support() * h / dx).ceil() as i32 + 1;
    let mut s = (0.0, 0.0, 0.0, 0.0);
    let side = (2 * m + 1) as usize;
    for t in 0..side.pow(D as u32) {
        let mut off = [0.0; D];
        let mut u = t;
        for o in &mut off {
            *o = ((u % side) as i32 - m) as f64 * dx;
            u /= side;
        }
        let r = off.iter().map(|x| x * x).sum::<f64>().sqrt();
        s.0 += k.w(r, h, D);
        s.1 -= k.f(r, h, D) * off[0] * off[0];
        s.2 += k.laplacian(r, h, D);
        s.3 += k.laplacian(r, h, D) * off[0] * off[0];
    }
    s
}

/// Regular grid on [0, 1]^D with spacing 1/l, and the indices of the deep interior: the
/// points whose neighbours (within support·h) all have a full neighbourhood themselves.
fn grid<const D: usize>(l: usize, reach: f64) -> (Vec<[f64; D]>, Vec<usize>) {
    let dx = 1.0 / l as f64;
    let side = l + 1;
    let pts: Vec<[f64; D]> = (0..side.pow(D as u32))
        .map(|t| {
            let mut p = [0.0; D];
            let mut u = t;
            for c in &mut p {
                *c = (u % side) as f64 * dx;
                u /= side;
            }
            p
        })
        .collect();
    let deep = (0..pts.len())
        .filter(|&a| {
            pts[a]
                .iter()
                .all(|&c| c > 2.0 * reach + dx && c < 1.0 - 2.0 * reach - dx)
        })
        .collect();
    (pts, deep)
}

#[test]
fn lattice_2d_linear_fields_and_quadratic_laplacian() {
    let l = 60;
    let dx = 1.0 / l as f64;
    // Bounds on the lattice errors (Poisson summation: the kernel's Fourier transform at
    // the reciprocal lattice, 2π/Δx). They are the exact lattice values (−3.62e-2, −2.0e-3,
    // 1.06e-2, −1.39e-3 for R − 1; 7.5e-2, 1.1e-2, 0.113, −1.38e-2 for the direct form)
    // with a small margin; the Gaussian's are dominated by its truncation at 3h (the jump
    // e⁻⁹ gives a boundary term 9 e⁻⁹ ≈ 1.1e-3 in R). What is tested to round-off is that
    // every operator equals its lattice prediction in the deep interior.
    for (k, hf, bound_r, bound_direct) in [
        (Kernel::WendlandC2, 1.3, 0.04, 0.08),
        (Kernel::WendlandC2, 2.0, 2.5e-3, 0.012),
        (Kernel::CubicSpline, 1.3, 0.012, 0.12),
        (Kernel::Gaussian, 1.3, 1.6e-3, 0.015),
    ] {
        let h = hf * dx;
        let (pts, deep) = grid::<2>(l, k.support() * h);
        assert!(deep.len() > 100);
        let (sw, sfx2, slap, slapx2) = lattice_sums::<2>(k, h, dx);
        // R: exactness ratio of every first-order operator on the lattice (module docs)
        let r = sfx2 / sw;
        assert!(
            (r - 1.0).abs() < bound_r,
            "{k:?} h={hf}dx: R - 1 = {}",
            r - 1.0
        );
        let sph = Sph::new(&pts, k, Smoothing::Fixed(h)).unwrap();
        let f: Vec<f64> = pts.iter().map(|p| 2.0 * p[0] - 3.0 * p[1] + 1.0).collect();
        for form in [GradientForm::Symmetric, GradientForm::Difference] {
            let [gx, gy] = sph.gradient(form, None).unwrap();
            let (fx, fy) = (gx.matvec(&f), gy.matvec(&f));
            for &a in &deep {
                assert!(
                    (fx[a] - 2.0 * r).abs() < 1e-9,
                    "{k:?} {form:?} d/dx at {a}: {}",
                    fx[a]
                );
                assert!(
                    (fy[a] + 3.0 * r).abs() < 1e-9,
                    "{k:?} {form:?} d/dy at {a}: {}",
                    fy[a]
                );
            }
            // eq. 4.17 of a constant vanishes in the deep interior by lattice symmetry only
            let c = gx.matvec(&vec![1.0; pts.len()]);
            for &a in &deep {
                assert!(
                    c[a].abs() < 1e-9,
                    "{k:?} {form:?} constant at {a}: {}",
                    c[a]
                );
            }
        }
        let [dxo, dyo] = sph.divergence(None).unwrap();
        let vx: Vec<f64> = pts.iter().map(|p| p[0]).collect();
        let vy: Vec<f64> = pts.iter().map(|p| p[1]).collect();
        let (ax, ay) = (dxo.matvec(&vx), dyo.matvec(&vy));
        for &a in &deep {
            assert!((ax[a] + ay[a] - 2.0 * r).abs() < 1e-9, "{k:?} div x at {a}");
        }
        // Brookshaw of x² + y²: 4 R (≈ 4)
        let q: Vec<f64> = pts.iter().map(|p| p[0] * p[0] + p[1] * p[1]).collect();
        let lq = sph
            .laplacian(LaplacianForm::Brookshaw, None)
            .unwrap()
            .matvec(&q);
        for &a in &deep {
            assert!(
                (lq[a] - 4.0 * r).abs() < 1e-8 * 4.0,
                "{k:?} Brookshaw at {a}: {}",
                lq[a]
            );
        }
        // direct eq. 5.4 of x² + y²: V (|x_a|² S0 + 2 S2); not translation invariant (S0 ≠ 0)
        let ld = sph
            .laplacian(LaplacianForm::Direct, None)
            .unwrap()
            .matvec(&q);
        let v = 1.0 / sw;
        for &a in &deep {
            let want = v * (q[a] * slap + 2.0 * slapx2);
            assert!(
                (ld[a] - want).abs() < 1e-8 * want.abs().max(1.0),
                "{k:?} direct at {a}"
            );
        }
        // at the origin the direct form gives V Σ ∇²W x² ≈ 2 (and a constant gives V S0 ≠ 0)
        let at0 = v * slapx2;
        assert!(
            (at0 / 2.0 - 1.0).abs() < bound_direct,
            "{k:?}: V Σ∇²W x² = {at0}"
        );
    }
}

#[test]
fn brookshaw_of_x_squared_on_1d_grid_is_2() {
    let l = 400;
    let dx = 1.0 / l as f64;
    // |R − 1| bounds as in the 2D test: exact lattice values 7.47e-3, 1.88e-2, −1.22e-3
    // (Gaussian: truncation term 6 σ₁ e⁻⁹ ≈ 4.2e-4 plus aliasing of the jump) with a margin.
    for (k, hf, bound) in [
        (Kernel::WendlandC2, 1.3, 8e-3),
        (Kernel::CubicSpline, 1.3, 0.02),
        (Kernel::Gaussian, 1.3, 1.5e-3),
    ] {
        let h = hf * dx;
        let (pts, deep) = grid::<1>(l, k.support() * h);
        let (sw, sfx2, _, _) = lattice_sums::<1>(k, h, dx);
        let r = sfx2 / sw;
        assert!((r - 1.0).abs() < bound, "{k:?}: R - 1 = {}", r - 1.0);
        let sph = Sph::new(&pts, k, Smoothing::Fixed(h)).unwrap();
        let f: Vec<f64> = pts.iter().map(|p| p[0] * p[0]).collect();
        let y = sph
            .laplacian(LaplacianForm::Brookshaw, None)
            .unwrap()
            .matvec(&f);
        for &a in &deep {
            assert!((y[a] - 2.0 * r).abs() < 1e-8, "{k:?} at {a}: {}", y[a]);
            assert!((y[a] - 2.0).abs() < 2.0 * bound);
        }
        // adaptive h on a regular grid (k = 2: spacing = dx) is the same operator
        let ad = Sph::new(&pts, k, Smoothing::Adaptive { eta: hf, k: 2 }).unwrap();
        let ya = ad
            .laplacian(LaplacianForm::Brookshaw, None)
            .unwrap()
            .matvec(&f);
        for &a in &deep {
            assert!((ya[a] - y[a]).abs() < 1e-8);
        }
    }
}

#[test]
fn bad_parameters_are_rejected() {
    let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]];
    let k = Kernel::WendlandC2;
    assert!(matches!(
        Sph::new(&pts, k, Smoothing::Fixed(0.0)),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        Sph::new(&pts, k, Smoothing::Fixed(f64::NAN)),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        Sph::new(&pts, k, Smoothing::Adaptive { eta: -1.0, k: 1 }),
        Err(Error::InvalidInput(_))
    ));
    assert!(matches!(
        Sph::new(&pts, k, Smoothing::Adaptive { eta: 1.3, k: 6 }),
        Err(Error::TooFewPoints { .. })
    ));
    let dup = [[0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [1.0, 1.0]];
    assert!(matches!(
        Sph::new(&dup, k, Smoothing::Adaptive { eta: 1.3, k: 2 }),
        Err(Error::Duplicate {
            first: 0,
            second: 1
        })
    ));
    // the same with the copies among many points (the internal relabelling must not leak
    // into the indices named)
    let mut many: Vec<[f64; 2]> = (0..3000)
        .map(|i| [f64::from(i % 60) * 0.1, f64::from(i / 60) * 0.1])
        .collect();
    many[2999] = many[1234];
    many[17] = many[1234];
    assert!(matches!(
        Sph::new(&many, k, Smoothing::Adaptive { eta: 1.3, k: 2 }),
        Err(Error::Duplicate {
            first: 17,
            second: 1234
        })
    ));
    assert!(matches!(
        Sph::new(&[[f64::NAN]], k, Smoothing::Fixed(1.0)),
        Err(Error::NonFinite { index: 0 })
    ));
}
