//! The cell polygons against the cells' areas: a polygon with no arc has the area `V_a`
//! the geometry integrated (to round-off), one with arcs lacks at most the circular
//! segments under its chords (the analytic bound `πR²θ²/6`, and the exact deficit of a
//! lone disk and of a lattice column's top cell); every polygon is convex,
//! counter-clockwise, inside its disk and holds its particle — with a free surface,
//! walls, a periodic box, and the one-axis periodic closure with disks.

use super::*;
use crate::geometry::moving::Boundary;
use crate::geometry::voronoi::free_surface::tests::blob as blob_in;
use crate::geometry::voronoi::tests::random_points as uniform;
use crate::geometry::voronoi::Rect;
use std::f64::consts::PI;

fn geometry(pts: &[[f64; 2]], h: f64, eta: f64, boundary: Boundary) -> VoronoiGeometry {
    let mut g = VoronoiGeometry::new(vec![h; pts.len()], eta, boundary).unwrap();
    g.update(pts).unwrap();
    g
}

/// `n` points uniform in the unit disk.
fn blob(n: usize, seed: u64) -> Vec<[f64; 2]> {
    blob_in(n, seed, None)
}

/// Signed area of `poly` (shoelace relative to `o`).
fn area(poly: &[[f64; 2]], o: [f64; 2]) -> f64 {
    let k = poly.len();
    (0..k)
        .map(|i| {
            let (p, q) = (poly[i], poly[(i + 1) % k]);
            0.5 * ((p[0] - o[0]) * (q[1] - o[1]) - (p[1] - o[1]) * (q[0] - o[0]))
        })
        .sum()
}

/// Convex, counter-clockwise (every turn ≥ −1e-9 rad, the turns add up to one full turn,
/// hence simple), within `r` of the particle `o` and holding it strictly.
fn check_shape(poly: &[[f64; 2]], o: [f64; 2], r: f64, what: &str) {
    let k = poly.len();
    assert!(k >= 3, "{what}: {k} vertices");
    let scale = poly
        .iter()
        .map(|p| (p[0] - o[0]).hypot(p[1] - o[1]))
        .fold(0.0f64, f64::max);
    if r.is_finite() {
        assert!(
            scale <= r * (1.0 + 1e-12),
            "{what}: reaches {scale} > R = {r}"
        );
    }
    let edge = |i: usize| {
        let (p, q) = (poly[i % k], poly[(i + 1) % k]);
        [q[0] - p[0], q[1] - p[1]]
    };
    let mut turning = 0.0;
    for i in 0..k {
        let (e, f) = (edge(i), edge(i + 1));
        assert!(e != [0.0; 2], "{what}: repeated vertex {i}");
        let turn = (e[0] * f[1] - e[1] * f[0]).atan2(e[0] * f[0] + e[1] * f[1]);
        assert!(turn >= -1e-9, "{what}: turn {turn} at vertex {}", i + 1);
        turning += turn;
        // the particle is strictly on the left of every edge
        let p = poly[i];
        let side = e[0] * (o[1] - p[1]) - e[1] * (o[0] - p[0]);
        assert!(side > 0.0, "{what}: particle not inside edge {i} ({side})");
    }
    assert!(
        (turning - 2.0 * PI).abs() < 1e-9,
        "{what}: total turning {turning}"
    );
}

/// Every cell of `g` at chord angle `theta`: shape, and the area against `V_a` — to
/// `1e-12 V_a` without arc, else `0 ≤ V_a − |P_a| ≤ πR²θ²/6` (plus round-off).
/// Returns the largest deficit `(V_a − |P_a|)/R²` of a surface cell.
fn check_all(g: &VoronoiGeometry, pts: &[[f64; 2]], r: f64, theta: f64, what: &str) -> f64 {
    let cells = g.cell_polygons(theta).unwrap();
    assert_eq!(cells.len(), pts.len());
    let mut worst = 0.0f64;
    for (a, &o) in pts.iter().enumerate() {
        let poly = cells.polygon(a);
        let w = format!("{what}, cell {a}");
        check_shape(poly, o, r, &w);
        let (v, p) = (g.areas()[a], area(poly, o));
        if g.free_surface()[a] {
            let bound = PI * r * r * theta * theta / 6.0;
            let d = v - p;
            assert!(
                d >= -1e-12 * v && d <= bound + 1e-12 * v,
                "{w}: V = {v}, polygon {p}, deficit {d:e} vs bound {bound:e}"
            );
            worst = worst.max(d / (r * r));
        } else {
            assert!((v - p).abs() <= 1e-12 * v, "{w}: V = {v}, polygon {p}");
        }
    }
    worst
}

#[test]
fn lattice_column_polygons() {
    // a free column of 6 x 10 particles: interior cells are the s x s squares, the
    // outer ones closed by their disks
    let s = 0.1;
    let (nx, ny) = (6, 10);
    #[allow(clippy::cast_precision_loss)]
    let pts: Vec<[f64; 2]> = (0..nx * ny)
        .map(|k| [s * (k % nx) as f64, s * (k / nx) as f64])
        .collect();
    for eta in [0.71, 1.0, 1.5] {
        let g = geometry(&pts, s, eta, Boundary::Free);
        for theta in [DEFAULT_CHORD_ANGLE, 0.01] {
            check_all(&g, &pts, eta * s, theta, &format!("column, eta {eta}"));
        }
        let cells = g.cell_polygons(DEFAULT_CHORD_ANGLE).unwrap();
        for a in 0..nx * ny {
            let (i, j) = (a % nx, a / nx);
            if i > 0 && i < nx - 1 && j > 0 && j < ny - 1 {
                // an interior square: its four corners and nothing else
                assert_eq!(cells.polygon(a).len(), 4, "eta {eta}, cell {a}");
            }
        }
    }
    // a top cell (not a corner) at eta = 1 with walls at the sides and bottom: its arc
    // is the 2·asin(s/2R) = 60° arc above the two side faces; at θ = 0.15 rad that is
    // n = ⌈(π/3)/0.15⌉ = 7 chords, so it lacks exactly ½R²(π/3 − 7 sin(π/21)) of the
    // closed form
    #[allow(clippy::cast_precision_loss)]
    let tank = Rect::new(-0.5 * s, -0.5 * s, (nx as f64 - 0.5) * s, 20.0 * s);
    let g = geometry(&pts, s, 1.0, Boundary::Walls(tank));
    let cells = g.cell_polygons(0.15).unwrap();
    let a = (ny - 1) * nx + 2;
    let r = s;
    let top = s * s / 2.0 + 0.5 * s * (r * r - s * s / 4.0).sqrt() + r * r * (s / (2.0 * r)).asin();
    let deficit = 0.5 * r * r * (PI / 3.0 - 7.0 * (PI / 21.0).sin());
    let p = area(cells.polygon(a), pts[a]);
    assert!(
        (p - (top - deficit)).abs() < 1e-15,
        "{p} vs {}",
        top - deficit
    );
    // the four corners of its faces (two on the circle) and six chord points between
    assert_eq!(cells.polygon(a).len(), 4 + 6);
    check_all(&g, &pts, r, DEFAULT_CHORD_ANGLE, "column in a tank");
}

#[test]
fn a_lone_disk_is_a_regular_polygon() {
    let r = 0.25;
    let pts = [[0.0, 0.0], [2.0 * r, 0.0], [5.0, 5.0]];
    let g = geometry(&pts, r, 1.0, Boundary::Free);
    for theta in [DEFAULT_CHORD_ANGLE, 0.3, PI / 2.0] {
        let cells = g.cell_polygons(theta).unwrap();
        #[allow(clippy::cast_possible_truncation, clippy::cast_sign_loss)]
        let n = (2.0 * PI / theta).ceil() as usize;
        #[allow(clippy::cast_precision_loss)]
        let exact = 0.5 * r * r * n as f64 * (2.0 * PI / n as f64).sin();
        for (a, &o) in pts.iter().enumerate() {
            assert_eq!(cells.polygon(a).len(), n);
            let p = area(cells.polygon(a), o);
            assert!((p - exact).abs() < 1e-15, "theta {theta}: {p} vs {exact}");
            check_shape(cells.polygon(a), o, r, "lone disk");
        }
    }
}

#[test]
fn an_arc_past_half_a_turn() {
    // two particles 0.6 R apart (and one far away): each cell is its disk less the cap
    // beyond the bisector at 0.3 R, with an arc of ψ = 2π − 2 acos(0.3) = 214.9°, i.e.
    // 22 chords of at most 10°
    let r = 0.25;
    let pts = [[0.0, 0.0], [0.6 * r, 0.0], [5.0, 5.0]];
    let g = geometry(&pts, r, 1.0, Boundary::Free);
    let c = 0.3 * r;
    let cap = r * r * (c / r).acos() - c * (r * r - c * c).sqrt();
    let cell = PI * r * r - cap;
    let psi = 2.0 * PI - 2.0 * 0.3f64.acos();
    let n = 22.0;
    assert!((psi / DEFAULT_CHORD_ANGLE).ceil() == n);
    let cells = g.cell_polygons(DEFAULT_CHORD_ANGLE).unwrap();
    for a in 0..2 {
        assert!((g.areas()[a] - cell).abs() < 1e-15);
        let poly = cells.polygon(a);
        // the two ends of the face, 21 chord points between
        assert_eq!(poly.len(), 2 + 21);
        let exact = cell - 0.5 * r * r * (psi - n * (psi / n).sin());
        let p = area(poly, pts[a]);
        assert!((p - exact).abs() < 1e-15, "{p} vs {exact}");
        check_shape(poly, pts[a], r, "pair");
    }
}

#[test]
fn random_blobs_with_a_free_surface() {
    for (seed, n) in [(1, 40), (2, 200), (3, 600)] {
        let pts = blob(n, seed);
        #[allow(clippy::cast_precision_loss)]
        let h = (PI / n as f64).sqrt();
        for eta in [0.8, 1.0, 1.5, 3.0] {
            let g = geometry(&pts, h, eta, Boundary::Free);
            let what = format!("blob {n}, eta {eta}");
            let worst = check_all(&g, &pts, eta * h, DEFAULT_CHORD_ANGLE, &what);
            let fine = check_all(&g, &pts, eta * h, 0.02, &what);
            // the deficit shrinks as θ²: (0.02 / 0.1745)² = 1/76
            assert!(
                worst > 0.0 && fine < worst / 40.0,
                "{what}: {worst:e} {fine:e}"
            );
        }
    }
}

#[test]
fn random_clouds_in_a_box() {
    let tank = Rect::new(0.0, 0.0, 1.0, 0.7);
    let pts = uniform(300, 4, tank);
    let h = (tank.area() / 300.0).sqrt();
    for eta in [0.8, 1.2, 2.0, f64::INFINITY] {
        let g = geometry(&pts, h, eta, Boundary::Walls(tank));
        check_all(
            &g,
            &pts,
            eta * h,
            DEFAULT_CHORD_ANGLE,
            &format!("box, eta {eta}"),
        );
        let total: f64 = (0..pts.len())
            .map(|a| area(g.cell_polygons(0.1).unwrap().polygon(a), pts[a]))
            .sum();
        if eta.is_infinite() {
            // no disks: the polygons tile the box
            assert!((total - tank.area()).abs() < 1e-12, "{total}");
        }
    }
}

#[test]
fn periodic_boxes() {
    // doubly periodic without disks (taylor-green, periodic-box): exact polygons that
    // tile one period; then one periodic axis with disks across a gap (poiseuille)
    let period = Rect::new(0.0, 0.0, 1.0, 0.8);
    let pts = uniform(250, 5, period);
    let g = geometry(&pts, 0.05, f64::INFINITY, Boundary::Periodic(period));
    check_all(&g, &pts, f64::INFINITY, DEFAULT_CHORD_ANGLE, "periodic");
    let cells = g.cell_polygons(DEFAULT_CHORD_ANGLE).unwrap();
    let total: f64 = (0..pts.len()).map(|a| area(cells.polygon(a), pts[a])).sum();
    assert!((total - period.area()).abs() < 1e-12, "{total}");
    assert!(
        cells
            .vertices
            .iter()
            .any(|v| v[0] < 0.0 || v[0] > 1.0 || v[1] < 0.0 || v[1] > 0.8),
        "some cells reach across the period"
    );
    // a channel 0 ≤ y < 0.5 periodic in x, in a period grown by a gap of 4ηh in y
    let h = 0.05;
    let eta = 1.0;
    let chan = Rect::new(0.0, 0.0, 1.0, 0.5);
    let pts = uniform(200, 6, chan);
    let grown = Rect::new(0.0, 0.0, 1.0, 0.5 + 4.0 * eta * h);
    let g = geometry(&pts, h, eta, Boundary::Periodic(grown));
    assert!(g.free_surface().iter().any(|&f| f));
    check_all(&g, &pts, eta * h, DEFAULT_CHORD_ANGLE, "channel");
}

#[test]
fn bad_chord_angles_are_rejected() {
    let pts = blob(20, 7);
    let g = geometry(&pts, 0.3, 1.0, Boundary::Free);
    for theta in [0.0, -0.1, 1.6, f64::NAN, f64::INFINITY] {
        assert!(g.cell_polygons(theta).is_err(), "{theta}");
    }
    let fresh = VoronoiGeometry::new(vec![0.3; 20], 1.0, Boundary::Free).unwrap();
    assert!(fresh.cell_polygons(0.1).is_err());
}
