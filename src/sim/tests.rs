//! Tests of the simulation engine against exact answers: the pressure force against
//! finite differences of the discrete internal energy, exact momentum balance, the
//! viscous operators on a quadratic field, the hydrostatic wall pressure, determinism
//! across threads and restarts, blow-up and bad-input errors.

use rand::{rngs::SmallRng, Rng, SeedableRng};

use super::*;

/// A jittered `n × n` lattice in the periodic unit square with random velocities.
fn periodic_cloud(n: usize, jitter: f64, seed: u64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, f64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let dx = 1.0 / n as f64;
    let mut x = Vec::new();
    let mut v = Vec::new();
    for j in 0..n {
        for i in 0..n {
            x.push([
                (i as f64 + 0.5 + jitter * (rng.random::<f64>() - 0.5)) * dx,
                (j as f64 + 0.5 + jitter * (rng.random::<f64>() - 0.5)) * dx,
            ]);
            v.push([rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5]);
        }
    }
    (x, v, dx)
}

fn periodic_sim(
    x: Vec<[f64; 2]>,
    v: Vec<[f64; 2]>,
    dx: f64,
    f: impl FnOnce(&mut Params<2>),
) -> Simulation<2> {
    let n = x.len();
    let mut p = Params::new(dx);
    p.c0 = 10.0;
    f(&mut p);
    let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
    // masses vary by ±20 % so that nothing relies on equal masses
    let m: Vec<f64> = (0..n)
        .map(|a| dx * dx * (1.0 + 0.2 * ((a * 7919 % 13) as f64 / 12.0 - 0.5)))
        .collect();
    Simulation::new(x, v, m, vec![true; n], Some(dom), p).unwrap()
}

#[test]
fn pressure_force_is_minus_the_gradient_of_the_internal_energy() {
    // E(x) = Σ_b m_b e(ρ_b(x)), ρ_b = m_b Σ_c W_bc: the force of eq. 4.17 is −∂E/∂x_a
    for (background, clamp, kernel) in [
        (0.0, false, Kernel::WendlandC2),
        (20.0, false, Kernel::CubicSpline),
        (0.0, true, Kernel::WendlandC2),
        (5.0, true, Kernel::Gaussian),
    ] {
        let (x, v, dx) = periodic_cloud(12, 0.6, 3);
        let setup = |p: &mut Params<2>| {
            p.background = background;
            p.clamp = clamp;
            p.kernel = kernel;
        };
        let zero = vec![[0.0; 2]; x.len()];
        let sim = periodic_sim(x.clone(), zero.clone(), dx, setup);
        let st = sim.state();
        // some density below ρ₀ so that the clamp is exercised
        let below = st.rho.iter().filter(|&&r| r < 1.0).count();
        assert!(below > 10 && below < x.len() - 10, "{below}");
        for a in [0usize, 17, 63, 100] {
            for i in 0..2 {
                let d = 1e-6 * dx;
                let mut e = [0.0; 2];
                for (k, s) in [(0, d), (1, -d)] {
                    let mut xp = x.clone();
                    xp[a][i] += s;
                    let sp = periodic_sim(xp, zero.clone(), dx, setup);
                    e[k] = sp.monitors().internal;
                }
                let fd = -(e[0] - e[1]) / (2.0 * d);
                let got = st.m[a] * st.acc[a][i];
                let scale = st.m[a] * st.acc[a][0].hypot(st.acc[a][1]);
                assert!(
                    (got - fd).abs() <= 1e-5 * scale + 1e-12,
                    "{kernel:?} pb {background} clamp {clamp} a {a} i {i}: {got} vs {fd}"
                );
            }
        }
        drop(v);
    }
}

#[test]
fn momentum_is_conserved_to_round_off_by_every_force() {
    for (nu, op, alpha) in [
        (0.0, ViscousOperator::Morris, 0.0),
        (0.05, ViscousOperator::Morris, 0.0),
        (0.05, ViscousOperator::Monaghan, 0.0),
        (0.0, ViscousOperator::Morris, 0.5),
    ] {
        let (x, v, dx) = periodic_cloud(16, 0.5, 9);
        let sim = periodic_sim(x, v, dx, |p| {
            p.nu = nu;
            p.viscous = op;
            p.alpha = alpha;
            p.background = 30.0;
        });
        let st = sim.state();
        let mut tot = [0.0; 2];
        let mut scale = 0.0;
        for a in 0..st.len() {
            for i in 0..2 {
                tot[i] += st.m[a] * st.acc[a][i];
                scale += (st.m[a] * st.acc[a][i]).abs();
            }
        }
        assert!(scale > 0.0);
        for t in tot {
            assert!(
                t.abs() <= 1e-14 * scale,
                "{op:?} nu {nu} alpha {alpha}: {t} vs {scale}"
            );
        }
    }
}

#[test]
fn central_forces_conserve_angular_momentum_in_a_free_cluster() {
    // no domain, no walls: pressure, Monaghan viscosity and artificial viscosity are
    // central, so Σ x_a × m_a a_a = 0
    let (x, v, dx) = periodic_cloud(10, 0.5, 5);
    let n = x.len();
    let mut p = Params::new(dx);
    p.nu = 0.05;
    p.viscous = ViscousOperator::Monaghan;
    p.alpha = 0.3;
    let m = vec![dx * dx; n];
    let sim = Simulation::new(x.clone(), v, m, vec![true; n], None, p).unwrap();
    let st = sim.state();
    let (mut lz, mut scale) = (0.0, 0.0);
    for a in 0..n {
        let f = [st.m[a] * st.acc[a][0], st.m[a] * st.acc[a][1]];
        let t = x[a][0] * f[1] - x[a][1] * f[0];
        lz += t;
        scale += t.abs();
    }
    assert!(lz.abs() <= 1e-13 * scale, "{lz} vs {scale}");
}

#[test]
fn viscous_operators_equal_their_lattice_sums_on_a_shear_parabola() {
    // v = ((y − ½)², 0) on a lattice periodic in x: ∇²v = (2, 0), ∇·v = 0. Interior
    // rows must equal the operators' sums over the infinite lattice, computed here
    // directly from the kernel; those sums tend to 2ν: Morris is within 0.3 % at
    // h = 2Δx, Monaghan's form is 4.2 % low (the square lattice's fourth moments are
    // not isotropic).
    let n = 40;
    let dx = 1.0 / n as f64;
    let h = 2.0 * dx;
    let nu = 0.1;
    let mut x = Vec::new();
    let mut v = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let y = (j as f64 + 0.5) * dx;
            x.push([(i as f64 + 0.5) * dx, y]);
            v.push([(y - 0.5) * (y - 0.5), 0.0]);
        }
    }
    let k = Kernel::WendlandC2.fixed(h, 2).unwrap();
    // lattice sums around the origin for v_b − v_a with v = (y², 0) (the constant and
    // linear parts of the parabola cancel by symmetry)
    let (mut sw, mut morris, mut monaghan) = (0.0, 0.0, 0.0);
    for j in -8i32..=8 {
        for i in -8i32..=8 {
            let (bx, by) = (f64::from(i) * dx, f64::from(j) * dx);
            let r = bx.hypot(by);
            sw += k.w(r);
            if r > 0.0 {
                let vab = -(by * by); // v_a − v_b
                let f = k.f(r);
                morris += f * vab;
                monaghan += vab * (-bx) / (r * r + 1e-3 * h * h) * f * (-bx);
            }
        }
    }
    let vol = 1.0 / sw;
    let want = [
        (ViscousOperator::Morris, 2.0 * nu * vol * morris, 0.003),
        (ViscousOperator::Monaghan, 8.0 * nu * vol * monaghan, 0.045),
    ];
    for (op, exact, cont) in want {
        let mut p = Params::new(dx);
        p.h = h;
        p.skin = 0.2 * dx;
        p.nu = nu;
        p.viscous = op;
        let dom = Domain::new([0.0, 0.0], [1.0, 1.0], [true, false]).unwrap();
        let m = vec![dx * dx; x.len()];
        let sim =
            Simulation::new(x.clone(), v.clone(), m, vec![true; x.len()], Some(dom), p).unwrap();
        let st = sim.state();
        assert!(
            (exact / (2.0 * nu) - 1.0).abs() < cont,
            "{op:?} lattice sum {exact}"
        );
        let mut checked = 0;
        for a in 0..x.len() {
            // a kernel support (4Δx) away from the open ends in y: the pressure is
            // uniform there, so the acceleration is the viscous term alone
            if (0.15..0.85).contains(&x[a][1]) {
                assert!(
                    (st.acc[a][0] - exact).abs() < 1e-10 * exact,
                    "{op:?} {a}: {} vs {exact}",
                    st.acc[a][0]
                );
                assert!(st.acc[a][1].abs() < 1e-10, "{op:?} {a}: {}", st.acc[a][1]);
                checked += 1;
            }
        }
        assert!(checked > 1000);
    }
}

/// A tank `[0, w] × [0, ht]` with `layers` wall layers, fluid `nx × ny` at rest with the
/// hydrostatic density (masses `ρ_h(y) V_lattice`).
fn tank(
    nx: usize,
    ny: usize,
    wx: usize,
    layers: usize,
    g: f64,
) -> (Vec<[f64; 2]>, Vec<f64>, Vec<bool>, Params<2>, Domain<2>) {
    let dx = 1.0 / ny as f64;
    let hgt = ny as f64 * dx;
    let mut p = Params::new(dx);
    p.rho0 = 1000.0;
    p.c0 = 10.0 * (2.0 * g * hgt).sqrt();
    p.clamp = true;
    p.body = [0.0, -g];
    let eos = Tait::new(p.rho0, p.c0, 7, 0.0, true).unwrap();
    // lattice volume 1/Σ W on an infinite lattice
    let k = p.kernel.fixed(p.h, 2).unwrap();
    let mut s = 0.0;
    for j in -6i32..=6 {
        for i in -6i32..=6 {
            s += k.w(f64::from(i).hypot(f64::from(j)) * dx);
        }
    }
    let vlat = 1.0 / s;
    let (mut x, mut m, mut fl) = (Vec::new(), Vec::new(), Vec::new());
    for j in 0..ny {
        for i in 0..nx {
            let y = (j as f64 + 0.5) * dx;
            x.push([(i as f64 + 0.5) * dx, y]);
            m.push(eos.density(p.rho0 * g * (hgt - y)) * vlat);
            fl.push(true);
        }
    }
    let l = layers as i64;
    let top = 2 * ny as i64;
    for j in -l..top {
        for i in -l..(wx as i64 + l) {
            let inside = i >= 0 && i < wx as i64 && j >= 0;
            if !inside {
                x.push([(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx]);
                m.push(p.rho0 * vlat);
                fl.push(false);
            }
        }
    }
    let dom = Domain::closed(
        [-(l as f64) * dx, -(l as f64) * dx],
        [(wx as i64 + l) as f64 * dx, 4.0],
    )
    .unwrap();
    (x, m, fl, p, dom)
}

#[test]
fn hydrostatic_start_has_the_barometric_wall_pressure_and_small_forces() {
    let g = 9.81;
    let (x, m, fl, p, dom) = tank(20, 20, 20, 3, g);
    let n = x.len();
    let sim = Simulation::new(x.clone(), vec![[0.0; 2]; n], m, fl.clone(), Some(dom), p).unwrap();
    let st = sim.state();
    let hgt = 1.0;
    // bottom wall particles under the middle of the tank: p_w = ρ₀ g (H − y_w) within 2 %
    for a in 0..n {
        if !fl[a] && (0.3..0.7).contains(&x[a][0]) && x[a][1] < 0.0 && x[a][1] > -0.06 {
            let want = 1000.0 * g * (hgt - x[a][1]);
            assert!(
                (st.p[a] - want).abs() < 0.02 * want,
                "wall {a} at {:?}: {} vs {want}",
                x[a],
                st.p[a]
            );
        }
    }
    // deep fluid: the pressure force balances gravity within a few % of g
    for a in 0..n {
        if fl[a] && (0.2..0.8).contains(&x[a][0]) && (0.1..0.7).contains(&x[a][1]) {
            assert!(st.acc[a][1].abs() < 0.05 * g, "fluid {a}: {:?}", st.acc[a]);
        }
    }
}

fn run_steps(sim: &mut Simulation<2>, k: u64) {
    sim.advance(k, f64::INFINITY).unwrap();
}

fn bits(sim: &Simulation<2>) -> Vec<u64> {
    let st = sim.state();
    let mut out: Vec<u64> = sim
        .positions()
        .iter()
        .flatten()
        .map(|c| c.to_bits())
        .collect();
    out.extend(st.v.iter().flatten().map(|c| c.to_bits()));
    out.extend(st.p.iter().map(|c| c.to_bits()));
    out.push(sim.t().to_bits());
    out
}

#[test]
fn restart_and_thread_count_give_the_same_bits() {
    let g = 9.81;
    let (x, m, fl, mut p, dom) = tank(10, 20, 30, 3, g);
    p.alpha = 0.1;
    let n = x.len();
    let make = || {
        Simulation::new(
            x.clone(),
            vec![[0.0; 2]; n],
            m.clone(),
            fl.clone(),
            Some(dom),
            p.clone(),
        )
        .unwrap()
    };
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let mut a = make();
            run_steps(&mut a, 150);
            let ck = a.checkpoint();
            run_steps(&mut a, 150);
            let mut b = make();
            b.restore(&ck).unwrap();
            run_steps(&mut b, 150);
            assert_eq!(bits(&a), bits(&b), "restart differs on {threads} thread(s)");
            assert_eq!(a.neighbour_builds(), b.neighbour_builds());
            assert!(a.neighbour_builds() > 2, "{}", a.neighbour_builds());
            (bits(&a), a.monitors())
        })
    };
    let (one, m1) = run(1);
    let (two, m2) = run(2);
    assert_eq!(one, two, "1 and 2 threads differ");
    assert_eq!(m1, m2);
}

#[test]
fn blow_up_names_the_step_and_particle() {
    let (x, v, dx) = periodic_cloud(10, 0.3, 1);
    let n = x.len();
    let mut p = Params::new(dx);
    p.time_step.fixed = Some(0.05); // ~50 times the acoustic limit
    let dom = Domain::closed([-0.5, -0.5], [1.5, 1.5]).unwrap();
    let mut sim = Simulation::new(x, v, vec![dx * dx; n], vec![true; n], Some(dom), p).unwrap();
    let e = sim.advance(10_000, f64::INFINITY).unwrap_err();
    let SimError::BlowUp { step, particle, .. } = &e else {
        panic!("{e}")
    };
    assert!(*step >= 1 && *particle < n, "{e}");
    let msg = e.to_string();
    assert!(
        msg.contains(&format!("step {step}")) && msg.contains("particle"),
        "{msg}"
    );
    assert!(sim.step().is_err(), "no stepping after a blow-up");
}

#[test]
fn bad_input_is_named() {
    let (x, v, dx) = periodic_cloud(6, 0.0, 1);
    let n = x.len();
    let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
    let mk = |x: Vec<[f64; 2]>, v: Vec<[f64; 2]>, fl: Vec<bool>| {
        Simulation::new(x, v, vec![dx * dx; n], fl, Some(dom), Params::new(dx))
    };
    let mut xo = x.clone();
    xo[5] = [xo[4][0] + 0.1 * dx, xo[4][1]];
    let mut fl = vec![true; n];
    fl[5] = false;
    let e = mk(xo, vec![[0.0; 2]; n], fl).unwrap_err().to_string();
    assert!(
        e.contains("fluid particle 4 and wall particle 5 overlap"),
        "{e}"
    );
    let mut xo = x.clone();
    xo[3] = [1.5, 0.5];
    // periodic axes wrap: outside a closed box instead
    let closed = Domain::closed([0.0, 0.0], [1.0, 1.0]).unwrap();
    let e = Simulation::new(
        xo,
        v.clone(),
        vec![dx * dx; n],
        vec![true; n],
        Some(closed),
        Params::new(dx),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("point 3") && e.contains("outside"), "{e}");
    let mut fl = vec![true; n];
    fl[0] = false;
    let e = mk(x.clone(), v.clone(), fl).unwrap_err().to_string();
    assert!(e.contains("wall particle 0 has velocity"), "{e}");
    let e = mk(x.clone(), v.clone(), vec![false; n])
        .unwrap_err()
        .to_string();
    assert!(e.contains("no fluid"), "{e}");
    let mut p = Params::new(dx);
    p.spacing = -1.0;
    let e = Simulation::new(
        x.clone(),
        v.clone(),
        vec![dx * dx; n],
        vec![true; n],
        Some(dom),
        p,
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("spacing"), "{e}");
    assert_eq!(SchemeName::from_name("voronoi"), Ok(SchemeName::Voronoi));
    assert!(SchemeName::from_name("nope")
        .unwrap_err()
        .to_string()
        .contains("expected \"sph\" or \"voronoi\""));
    assert!(ViscousOperator::from_name("nope").is_err());
    // a kernel support reaching half the period
    let mut p = Params::new(dx);
    p.h = 0.3;
    assert!(Simulation::new(x, v, vec![dx * dx; n], vec![true; n], Some(dom), p).is_err());
}

#[test]
fn time_step_rule() {
    let ts = TimeStep::default();
    assert_eq!(ts.dt(0.1, 10.0, 0.0, 0.0, 0.0), 0.25 * 0.1 / 10.0);
    assert!((ts.dt(0.1, 10.0, 1.0, 0.0, 0.0) - 0.125 * 0.01).abs() < 1e-15);
    assert_eq!(
        ts.dt(0.1, 1e-9, 0.0, 0.0, 4.0),
        0.25 * (0.1f64 / 4.0).sqrt()
    );
    let fixed = TimeStep {
        fixed: Some(1e-3),
        ..TimeStep::default()
    };
    assert_eq!(fixed.dt(0.1, 10.0, 1.0, 5.0, 5.0), 1e-3);
    assert!(TimeStep {
        acoustic: 0.0,
        ..TimeStep::default()
    }
    .check()
    .is_err());
}

#[test]
fn transport_shift_is_the_gradient_of_the_total_volume() {
    // m_a ã_a = −p_t Σ_b (V_a² + V_b²) ∇_a W_ab = p_t ∂(Σ_b V_b)/∂r_a, since
    // ∂V_b/∂r_a = −V_b² ∂(Σ_c W_bc)/∂r_a: the shift climbs the total volume, which a
    // uniform arrangement maximises
    let pt = 7.0;
    let total_volume = |x: &[[f64; 2]], dx: f64| -> f64 {
        let zero = vec![[0.0; 2]; x.len()];
        let sim = periodic_sim(x.to_vec(), zero, dx, |p| p.transport = Some(pt));
        sim.state().vol.iter().sum()
    };
    let (x, _, dx) = periodic_cloud(12, 0.6, 3);
    let zero = vec![[0.0; 2]; x.len()];
    let sim = periodic_sim(x.clone(), zero, dx, |p| p.transport = Some(pt));
    let st = sim.state();
    for a in [0usize, 31, 77, 140] {
        let scale = st.m[a] * st.acc_shift[a][0].hypot(st.acc_shift[a][1]) / pt;
        assert!(scale > 0.0);
        for i in 0..2 {
            let d = 1e-6 * dx;
            let (mut xp, mut xm) = (x.clone(), x.clone());
            xp[a][i] += d;
            xm[a][i] -= d;
            let fd = (total_volume(&xp, dx) - total_volume(&xm, dx)) / (2.0 * d);
            let got = st.m[a] * st.acc_shift[a][i] / pt;
            assert!(
                (got - fd).abs() <= 1e-6 * scale,
                "particle {a} axis {i}: {got} vs finite difference {fd}"
            );
        }
    }
    // on the perfect lattice there is nothing to shift
    let (x, _, dx) = periodic_cloud(12, 0.0, 5);
    let zero = vec![[0.0; 2]; x.len()];
    let sim = periodic_sim(x, zero, dx, |p| p.transport = Some(pt));
    let st = sim.state();
    let typical = pt * dx * dx / st.m[0] / dx;
    for s in &st.acc_shift {
        assert!(s[0].hypot(s[1]) <= 1e-12 * typical, "{s:?}");
    }
}

#[test]
fn transport_velocity_conserves_momentum_and_restarts_bit_for_bit() {
    let (x, v, dx) = periodic_cloud(16, 0.5, 11);
    let make = || {
        periodic_sim(x.clone(), v.clone(), dx, |p| {
            p.nu = 0.02;
            p.transport = Some(50.0);
        })
    };
    let mut sim = make();
    run_steps(&mut sim, 20);
    let st = sim.state();
    // after some steps ṽ ≠ v, so the stress A = ρ v ⊗ (ṽ − v) contributes
    let differs = (0..st.len()).filter(|&a| st.v_adv[a] != st.v[a]).count();
    assert_eq!(differs, st.len());
    let (mut tot, mut shift, mut scale) = ([0.0; 2], [0.0; 2], 0.0);
    for a in 0..st.len() {
        for i in 0..2 {
            tot[i] += st.m[a] * st.acc[a][i];
            shift[i] += st.m[a] * st.acc_shift[a][i];
            scale += (st.m[a] * st.acc[a][i]).abs() + (st.m[a] * st.acc_shift[a][i]).abs();
        }
    }
    for i in 0..2 {
        assert!(tot[i].abs() <= 1e-14 * scale, "{tot:?} vs {scale}");
        assert!(shift[i].abs() <= 1e-14 * scale, "{shift:?} vs {scale}");
    }
    // the restart recomputes ã from the positions: the same bits as the continued run
    let ck = sim.checkpoint();
    run_steps(&mut sim, 30);
    let mut again = make();
    again.restore(&ck).unwrap();
    run_steps(&mut again, 30);
    assert_eq!(bits(&sim), bits(&again));
}

#[test]
fn transport_needs_summation_density_without_a_clamp() {
    let (x, v, dx) = periodic_cloud(8, 0.0, 1);
    let n = x.len();
    let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
    for (clamp, density, pt, want) in [
        (true, DensityForm::Summation, 1.0, "clamp"),
        (
            false,
            DensityForm::Continuity { delta: 0.1 },
            1.0,
            "continuity",
        ),
        (
            false,
            DensityForm::Summation,
            -1.0,
            "transport background pressure",
        ),
        (
            false,
            DensityForm::Summation,
            f64::NAN,
            "transport background pressure",
        ),
    ] {
        let mut p = Params::new(dx);
        p.clamp = clamp;
        p.density = density;
        p.transport = Some(pt);
        let err = Simulation::with_density(
            x.clone(),
            v.clone(),
            vec![dx * dx; n],
            vec![true; n],
            Some(dom),
            p,
            Some(vec![1.0; n]),
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains(want), "{err}");
    }
}
