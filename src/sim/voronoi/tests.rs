//! The Voronoi scheme against exact answers: `Σ_a F_a = 0` on random periodic sets,
//! the force against central differences of the internal energy (periodic and free
//! surface), the exact continuity density of a fluid at rest, the FEM viscosity on a
//! quadratic field, the hydrostatic equilibrium of a lattice column with walls; the SME
//! viscosity exact on a quadratic field of a random set, and its FEM fallback at a free
//! surface.

use rand::{rngs::SmallRng, Rng, SeedableRng};

use super::super::*;

fn cloud(n: usize, jitter: f64, seed: u64) -> (Vec<[f64; 2]>, Vec<[f64; 2]>, f64) {
    let mut rng = SmallRng::seed_from_u64(seed);
    let dx = 1.0 / n as f64;
    let (mut x, mut v) = (Vec::new(), Vec::new());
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

fn params(dx: f64, f: impl FnOnce(&mut Params<2>)) -> Params<2> {
    let mut p = Params::new(dx);
    p.scheme = SchemeName::Voronoi;
    p.h = dx;
    p.skin = 0.3 * dx;
    p.c0 = 10.0;
    // the random sets of these tests put particles closer than half the spacing
    p.min_distance = 0.0;
    f(&mut p);
    p
}

fn masses(n: usize, dx: f64) -> Vec<f64> {
    (0..n)
        .map(|a| dx * dx * (1.0 + 0.2 * ((a * 7919 % 13) as f64 / 12.0 - 0.5)))
        .collect()
}

fn periodic(x: Vec<[f64; 2]>, v: Vec<[f64; 2]>, dx: f64, p: Params<2>) -> Simulation<2> {
    let n = x.len();
    let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
    Simulation::new(x, v, masses(n, dx), vec![true; n], Some(dom), p).unwrap()
}

fn total_force(sim: &Simulation<2>) -> ([f64; 2], f64) {
    let st = sim.state();
    let (mut tot, mut scale) = ([0.0; 2], 0.0);
    for a in 0..st.len() {
        for i in 0..2 {
            tot[i] += st.m[a] * st.acc[a][i];
            scale += (st.m[a] * st.acc[a][i]).abs();
        }
    }
    (tot, scale)
}

#[test]
fn forces_sum_to_zero_on_random_periodic_sets() {
    // pressure alone, with FEM or covolume viscosity, with artificial viscosity
    for (seed, jitter, background, nu, alpha, op) in [
        (1, 0.9, 0.0, 0.0, 0.0, VoronoiViscous::Fem),
        (2, 0.5, 30.0, 0.05, 0.0, VoronoiViscous::Fem),
        (3, 1.0, 5.0, 0.0, 0.0, VoronoiViscous::Fem),
        (4, 0.8, 5.0, 0.05, 0.0, VoronoiViscous::Covolume),
        (5, 0.8, 5.0, 0.0, 0.5, VoronoiViscous::Fem),
    ] {
        let (mut x, v, dx) = cloud(14, jitter, seed);
        // fully random positions for one case
        if seed == 3 {
            let mut rng = SmallRng::seed_from_u64(11);
            for p in &mut x {
                *p = [rng.random::<f64>(), rng.random::<f64>()];
            }
        }
        let sim = periodic(
            x,
            v,
            dx,
            params(dx, |p| {
                p.background = background;
                p.nu = nu;
                p.alpha = alpha;
                p.voronoi_viscous = op;
            }),
        );
        let (tot, scale) = total_force(&sim);
        assert!(scale > 0.0);
        for t in tot {
            assert!(t.abs() <= 1e-13 * scale, "seed {seed}: {t} vs {scale}");
        }
    }
}

#[test]
fn viscous_forces_keep_the_total_force_of_a_uniform_flow_zero() {
    // the FEM Laplacian of a constant field is zero: a uniform translation feels no force
    let (x, _, dx) = cloud(12, 0.6, 5);
    let n = x.len();
    for op in [
        VoronoiViscous::Fem,
        VoronoiViscous::Covolume,
        VoronoiViscous::Sme,
    ] {
        let sim = periodic(
            x.clone(),
            vec![[0.3, -0.2]; n],
            dx,
            params(dx, |p| {
                p.nu = 0.1;
                p.voronoi_viscous = op;
            }),
        );
        let nu0 = periodic(x.clone(), vec![[0.3, -0.2]; n], dx, params(dx, |_| {}));
        for a in 0..n {
            for i in 0..2 {
                let d = sim.state().acc[a][i] - nu0.state().acc[a][i];
                assert!(d.abs() < 1e-11, "{op:?} {a}: {d}");
            }
        }
    }
}

fn fd_check(
    make: &dyn Fn(Vec<[f64; 2]>) -> Simulation<2>,
    x: &[[f64; 2]],
    dx: f64,
    probe: &[usize],
) {
    let sim = make(x.to_vec());
    let st = sim.state();
    for &a in probe {
        for i in 0..2 {
            let d = 1e-6 * dx;
            let mut e = [0.0; 2];
            for (k, s) in [(0, d), (1, -d)] {
                let mut xp = x.to_vec();
                xp[a][i] += s;
                e[k] = make(xp).monitors().internal;
            }
            let fd = -(e[0] - e[1]) / (2.0 * d);
            let got = st.m[a] * st.acc[a][i];
            let scale = st.m[a] * st.acc[a][0].hypot(st.acc[a][1]);
            assert!(
                (got - fd).abs() <= 1e-5 * scale + 1e-12,
                "a {a} i {i}: {got} vs {fd}"
            );
        }
    }
}

#[test]
fn pressure_force_is_minus_the_gradient_of_the_internal_energy_periodic() {
    let (x, _, dx) = cloud(12, 0.7, 3);
    let n = x.len();
    let make =
        |x: Vec<[f64; 2]>| periodic(x, vec![[0.0; 2]; n], dx, params(dx, |p| p.background = 3.0));
    fd_check(&make, &x, dx, &[0, 17, 63, 100]);
}

#[test]
fn pressure_force_is_minus_the_gradient_of_the_internal_energy_free_surface() {
    // a jittered, compressed block with a free surface all round, no gravity, no walls:
    // the cells are closed by disks, the surface ones feel their arcs
    let (x, _, dx) = cloud(8, 0.5, 7);
    let x: Vec<[f64; 2]> = x
        .iter()
        .map(|p| [0.9 * p[0] + 1.0, 0.9 * p[1] + 1.0])
        .collect();
    let n = x.len();
    for clamp in [false, true] {
        let make = |x: Vec<[f64; 2]>| {
            let p = params(dx, |p| {
                p.clamp = clamp;
                p.eta = 1.2;
            });
            Simulation::new(x, vec![[0.0; 2]; n], masses(n, dx), vec![true; n], None, p).unwrap()
        };
        // surface (0, 7, 60) and interior (27, 36) particles
        fd_check(&make, &x, dx, &[0, 7, 27, 36, 60]);
        let sim = make(x.clone());
        let (tot, scale) = total_force(&sim);
        for t in tot {
            assert!(t.abs() <= 1e-13 * scale, "clamp {clamp}: {t} vs {scale}");
        }
    }
}

#[test]
fn fem_viscosity_is_exact_on_a_quadratic_field_of_a_periodic_lattice() {
    // v = (sin 2πy, 0) sampled on a lattice: the lumped FEM Laplacian on the square
    // lattice is the 5-point stencil, −(4/dx²) sin²(π dx) sin 2πy exactly
    let n = 16;
    let (x, _, dx) = cloud(n, 0.0, 1);
    let k = 2.0 * std::f64::consts::PI;
    let v: Vec<[f64; 2]> = x.iter().map(|p| [(k * p[1]).sin(), 0.0]).collect();
    let mk = |nu: f64| {
        let p = params(dx, |p| {
            p.nu = nu;
            p.background = 10.0;
        });
        let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
        Simulation::new(
            x.clone(),
            v.clone(),
            vec![dx * dx; n * n],
            vec![true; n * n],
            Some(dom),
            p,
        )
        .unwrap()
    };
    let (with, without) = (mk(0.01), mk(0.0));
    let s = (std::f64::consts::PI * dx).sin();
    for a in 0..n * n {
        let lap = (with.state().acc[a][0] - without.state().acc[a][0]) / 0.01;
        let exact = -4.0 / (dx * dx) * s * s * (k * x[a][1]).sin();
        assert!((lap - exact).abs() < 1e-9 * k * k, "{a}: {lap} vs {exact}");
    }
}

#[test]
fn sme_viscosity_is_exact_on_a_quadratic_field_of_a_random_periodic_set() {
    // masses equal to the cell areas make ρ = 1 everywhere, so the viscous acceleration
    // is ν Σ_b L_ab (v_b − v_a): the SME Laplacian, exact for v = (x² + y²/2, xy − y²),
    // ∇²v = (3, −2), wherever the neighbourhood does not wrap around the period
    let (x, _, dx) = cloud(16, 0.6, 7);
    let n = x.len();
    let dom = Domain::periodic([0.0, 0.0], [1.0, 1.0]).unwrap();
    let mk = |nu: f64, m: Vec<f64>, v: Vec<[f64; 2]>| {
        let p = params(dx, |p| {
            p.nu = nu;
            p.h = 1.3 * dx;
            p.voronoi_viscous = VoronoiViscous::Sme;
        });
        Simulation::new(x.clone(), v, m, vec![true; n], Some(dom), p).unwrap()
    };
    let areas = mk(0.0, vec![dx * dx; n], vec![[0.0; 2]; n])
        .state()
        .vol
        .clone();
    let v: Vec<[f64; 2]> = x
        .iter()
        .map(|p| [p[0] * p[0] + 0.5 * p[1] * p[1], p[0] * p[1] - p[1] * p[1]])
        .collect();
    let nu = 0.01;
    let (with, without) = (mk(nu, areas.clone(), v.clone()), mk(0.0, areas, v));
    assert_eq!(with.viscous_fallbacks(), 0);
    let reach = 2.6 * dx + 0.6 * dx;
    let mut checked = 0;
    for a in 0..n {
        if x[a].iter().any(|&c| c < reach || c > 1.0 - reach) {
            continue;
        }
        let lap: Vec<f64> = (0..2)
            .map(|i| (with.state().acc[a][i] - without.state().acc[a][i]) / nu)
            .collect();
        assert!(
            (lap[0] - 3.0).abs() < 1e-7 && (lap[1] + 2.0).abs() < 1e-7,
            "{a}: {lap:?}"
        );
        checked += 1;
    }
    assert!(checked > 40, "{checked}");
}

/// A lattice column `nx × ny` of spacing `dx` in a tank of `layers` wall layers (left,
/// right, bottom), hydrostatic density `ρ(p = ρ₀ g (H − y))`, masses `ρ dx²`.
fn tank(nx: usize, ny: usize, layers: usize, dx: f64, g: f64, c0: f64) -> Simulation<2> {
    tank_with(nx, ny, layers, dx, g, c0, |_| {})
}

/// [`tank`] with `f` applied to its parameters.
fn tank_with(
    nx: usize,
    ny: usize,
    layers: usize,
    dx: f64,
    g: f64,
    c0: f64,
    f: impl FnOnce(&mut Params<2>),
) -> Simulation<2> {
    let (rho0, h) = (1000.0, ny as f64 * dx);
    let eos = Tait::new(rho0, c0, 7, 0.0, true).unwrap();
    let (mut x, mut m, mut fluid, mut rho) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for j in 0..ny {
        for i in 0..nx {
            let y = (j as f64 + 0.5) * dx;
            let r = eos.density(rho0 * g * (h - y));
            x.push([(i as f64 + 0.5) * dx, y]);
            m.push(r * dx * dx);
            rho.push(r);
            fluid.push(true);
        }
    }
    let l = layers as i64;
    for j in -l..(ny as i64 + 3) {
        for i in -l..(nx as i64 + l) {
            if i >= 0 && i < nx as i64 && j >= 0 {
                continue;
            }
            x.push([(i as f64 + 0.5) * dx, (j as f64 + 0.5) * dx]);
            m.push(rho0 * dx * dx);
            rho.push(rho0);
            fluid.push(false);
        }
    }
    let n = x.len();
    let mut p = params(dx, |p| {
        p.rho0 = rho0;
        p.c0 = c0;
        p.clamp = true;
        p.body = [0.0, -g];
        p.density = DensityForm::Continuity { delta: 0.0 };
    });
    p.h = 1.3 * dx;
    f(&mut p);
    let lo = [-(l as f64) * dx, -(l as f64) * dx];
    let hi = [(nx as f64 + l as f64) * dx, 3.0 * h];
    let dom = Domain::closed(lo, hi).unwrap();
    Simulation::with_density(x, vec![[0.0; 2]; n], m, fluid, Some(dom), p, Some(rho)).unwrap()
}

#[test]
fn a_lattice_column_in_hydrostatic_balance_feels_only_its_density_excess() {
    // continuity density: ρ_a V_a is the initial ρ_a V_a(0), so the surface cells (larger,
    // closed by disks) keep the hydrostatic density p = ρ₀ g (H − y). On the lattice eq.
    // 4.14 is then the central difference of the linear pressure, also in the top row
    // (its arc pushes like p = 0 at y = H): m_a a_a = Δx² ρ₀ g ŷ − m_a g ŷ exactly, i.e.
    // a_y = g (ρ₀/ρ_a − 1), away from the walls. The wall rows see the Adami pressure,
    // exact for a linear field up to the O(gH/c₀²) density variation.
    let (g, dx, nx, ny) = (9.81, 0.05, 8, 10);
    let sim = tank(nx, ny, 2, dx, g, 10.0 * (2.0 * g * 0.5f64).sqrt());
    let st = sim.state();
    for a in 0..nx * ny {
        let (i, j) = (a % nx, a / nx);
        let ay = g * (1000.0 / st.rho[a] - 1.0);
        let acc = st.acc[a];
        let side = i == 0 || i == nx - 1;
        // the top corners also touch the wall particles above the fluid
        if j >= 1 && !(side && j == ny - 1) {
            assert!((acc[1] - ay).abs() < 1e-9 * g, "{a}: {} vs {ay}", acc[1]);
        }
        if !side {
            assert!(acc[0].abs() < 1e-9 * g, "{a}: {}", acc[0]);
        }
        // the top corners meet the contact line (wall cells above the fluid cut their arcs:
        // measured −0.06 g at t = 0, a local effect that settles); everything else
        // within the O(gH/c₀²) wall-extrapolation error
        if !(side && j == ny - 1) {
            assert!(acc[0].hypot(acc[1] - ay) < 1e-2 * g, "{a}: {acc:?}");
        }
    }
}

#[test]
fn surface_cells_are_closed_by_disks_and_keep_the_initial_density() {
    let (g, dx) = (9.81, 0.05);
    let sim = tank(6, 6, 2, dx, g, 30.0);
    let st = sim.state();
    let eos = Tait::new(1000.0, 30.0, 7, 0.0, true).unwrap();
    let r: f64 = dx; // η = 1
    let top =
        dx * dx / 2.0 + dx / 2.0 * (r * r - dx * dx / 4.0).sqrt() + r * r * (dx / (2.0 * r)).asin();
    for a in 0..36 {
        let (i, j) = (a % 6, a / 6);
        // interior cells are the lattice squares; the top row's (away from the side
        // walls' cells) are closed by disks
        if j < 5 {
            assert!((st.vol[a] - dx * dx).abs() < 1e-15, "{a}: {}", st.vol[a]);
        } else if (1..5).contains(&i) {
            assert!(
                (st.vol[a] - top).abs() < 1e-15,
                "{a}: {} vs {top}",
                st.vol[a]
            );
        }
        // continuity: ρ_a V_a = ρ_a(0) V_a(0), the hydrostatic density at t = 0
        let y = (j as f64 + 0.5) * dx;
        let exact = eos.density(1000.0 * g * (6.0 * dx - y));
        assert!(
            (st.rho[a] - exact).abs() < 1e-12 * exact,
            "{a}: {} vs {exact}",
            st.rho[a]
        );
    }
}

/// The centroidal shift of the transport velocity keeps every cell area to first order
/// (`D ã = 0` to the CG tolerance, against `D ã⁰` of the unprojected shift), still moves
/// towards the centroids (`Σ_a m_a ã_a · M_a > 0`: it descends the moment of inertia),
/// and leaves the total force zero after steps (the momentum flux of the shift is
/// pairwise).
#[test]
fn centroidal_shift_keeps_the_areas_and_the_momentum() {
    use crate::geometry::moving::{Boundary, VoronoiGeometry};
    use crate::geometry::voronoi::Rect;
    let (x, v, dx) = cloud(16, 0.6, 21);
    let n = x.len();
    let pt = 5.0 * 10.0 * 10.0;
    let mut sim = periodic(
        x,
        v,
        dx,
        params(dx, |p| {
            p.transport = Some(pt);
            p.nu = 0.01;
        }),
    );
    let check = |sim: &Simulation<2>| {
        let st = sim.state();
        let mut geo = VoronoiGeometry::new(
            vec![dx; n],
            f64::INFINITY,
            Boundary::Periodic(Rect::new(0.0, 0.0, 1.0, 1.0)),
        )
        .unwrap();
        let pts: Vec<[f64; 2]> = sim.positions().to_vec();
        geo.update(&pts).unwrap();
        let k = 2.0 * pt / (dx * dx);
        let a0: Vec<[f64; 2]> = (0..n)
            .map(|a| {
                let mo = geo.moments()[a].0;
                [k * mo[0] / st.m[a], k * mo[1] / st.m[a]]
            })
            .collect();
        let a1: Vec<[f64; 2]> = st.acc_shift.clone();
        let (mut d0, mut d1) = (vec![0.0; n], vec![0.0; n]);
        geo.volume_rate(&a0, &mut d0).unwrap();
        geo.volume_rate(&a1, &mut d1).unwrap();
        let inf = |d: &[f64]| d.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        assert!(inf(&d0) > 0.0);
        assert!(
            inf(&d1) < 1e-8 * inf(&d0),
            "D ã = {:e} vs D ã⁰ = {:e}",
            inf(&d1),
            inf(&d0)
        );
        let descent: f64 = (0..n)
            .map(|a| {
                let mo = geo.moments()[a].0;
                st.m[a] * (a1[a][0] * mo[0] + a1[a][1] * mo[1])
            })
            .sum();
        assert!(descent > 0.0, "{descent}");
    };
    check(&sim);
    sim.advance(20, f64::INFINITY).unwrap();
    check(&sim);
    let (tot, scale) = total_force(&sim);
    assert!(
        tot[0].abs() < 1e-13 * scale && tot[1].abs() < 1e-13 * scale,
        "{tot:?} of {scale}"
    );
}

/// `(|P_a|, V_a)` of every fluid particle: the area of its drawn polygon (chords of at most
/// `theta`) and the scheme's volume.
fn drawn_areas(sim: &Simulation<2>, theta: f64) -> Vec<(f64, f64, bool)> {
    let pts: Vec<[f64; 2]> = sim.positions().to_vec();
    let p = sim.params();
    let cells =
        super::cell_polygons(&pts, p.spacing, p.eta, sim.particles.domain(), theta).unwrap();
    let st = sim.state();
    (0..st.len())
        .filter(|&a| st.fluid[a])
        .map(|a| {
            let poly = cells.polygon(a);
            let k = poly.len();
            let o = pts[a];
            let area: f64 = (0..k)
                .map(|i| {
                    let (u, w) = (poly[i], poly[(i + 1) % k]);
                    0.5 * ((u[0] - o[0]) * (w[1] - o[1]) - (u[1] - o[1]) * (w[0] - o[0]))
                })
                .sum();
            // a cell with an arc has vertices on its circle
            let r = p.eta * p.spacing;
            let arc = poly
                .iter()
                .any(|v| ((v[0] - o[0]).hypot(v[1] - o[1]) - r).abs() < 1e-12 * r);
            (area, st.vol[a], arc)
        })
        .collect()
}

#[test]
fn drawn_cells_have_the_volumes_of_the_scheme() {
    // a tank after some steps of motion (the geometry repaired by flips) and a periodic
    // box: each fluid particle's polygon, built afresh from the positions, has the area
    // the scheme uses, less at most the segments under its chords (πR²θ²/6)
    let (g, dx) = (9.81, 0.05);
    let mut sim = tank(6, 8, 2, dx, g, 20.0);
    // shake it: the column is in balance, so start it moving sideways
    for a in 0..sim.state.len() {
        if sim.state.fluid[a] {
            sim.state.v[a] = [0.3 * (a as f64 * 0.7).sin(), 0.2 * (a as f64 * 1.3).cos()];
        }
    }
    sim.advance(30, f64::INFINITY).unwrap();
    let theta = crate::geometry::moving::DEFAULT_CHORD_ANGLE;
    let r = sim.params().eta * dx;
    let bound = std::f64::consts::PI * r * r * theta * theta / 6.0;
    let mut arcs = 0;
    for (a, (p, v, arc)) in drawn_areas(&sim, theta).into_iter().enumerate() {
        let d = v - p;
        assert!(d >= -1e-12 * v && d <= bound + 1e-12 * v, "{a}: {p} vs {v}");
        if arc {
            arcs += 1;
        } else {
            assert!(d.abs() <= 1e-12 * v, "{a}: {p} vs {v}");
        }
    }
    assert!(arcs >= 6, "{arcs} surface cells");
    // periodic, no disks: exact
    let (x, v, dx) = cloud(12, 0.6, 3);
    let mut sim = periodic(x, v, dx, params(dx, |_| {}));
    sim.advance(20, f64::INFINITY).unwrap();
    for (a, (p, v, _)) in drawn_areas(&sim, theta).into_iter().enumerate() {
        assert!((p - v).abs() <= 1e-12 * v, "{a}: {p} vs {v}");
    }
}

#[test]
fn sme_viscosity_falls_back_to_fem_at_the_free_surface() {
    // a lattice column at rest: the top row lies outside the hull of its neighbours and
    // has no SME row, except the two particles next to each side wall, which see a wall
    // particle above the surface within the support 2.6 Δx ((i + 1)² + 1 < 2.6² for
    // i ≤ 1 columns from the wall); of those, the second from each wall (i = 1) is
    // barely surrounded and its row has h² L_aa = +1.504 (anti-diffusive), so it falls
    // back too (measured, 4 + 2); below the top row every particle is surrounded
    let (g, dx, nx, ny) = (9.81, 0.05, 8, 10);
    let sim = tank_with(nx, ny, 3, dx, g, 30.0, |p| {
        p.nu = 1e-3;
        p.voronoi_viscous = VoronoiViscous::Sme;
    });
    assert_eq!(sim.viscous_fallbacks(), nx - 2);
}
