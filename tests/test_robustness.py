"""Regression tests for the fuzz finds in the geometry and the operators built on it.

Each test is named after one find (a panic, an abort, a hang, a silently wrong result)
and checks the fixed behaviour against an independent oracle (``tests/fuzz/oracles.py``:
exact rational predicates, cells clipped by the bisectors of *all* other points,
``math.hypot`` brute-force neighbours, an exact-area cotangent assembly) or checks
that the failure is a clear ``ValueError`` / ``TypeError`` / ``MemoryError`` naming the
argument. Cases that used to abort or hang the process run in a subprocess with a time
limit (and, for the allocation failures, an address-space limit).
"""

from __future__ import annotations

import math
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from fuzz.oracles import (
    check_delaunay,
    fem_lumped_oracle,
    knn_oracle,
    voronoi_oracle,
)

import partdiff as pdf


def run_isolated(code: str, timeout: float = 60.0, memory_mb: int | None = None):
    """Run ``code`` in a fresh interpreter; return ``(returncode, stdout, stderr)``.
    ``memory_mb`` limits the address space so an oversized allocation fails at once."""
    prelude = ""
    if memory_mb is not None:
        prelude = (
            "import resource\n"
            f"resource.setrlimit(resource.RLIMIT_AS, ({memory_mb << 20}, {memory_mb << 20}))\n"
        )
    r = subprocess.run(
        [sys.executable, "-c", prelude + textwrap.dedent(code)],
        check=False,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={"RAYON_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"},
    )
    return r.returncode, r.stdout, r.stderr


def assert_faces_match_clipping(vor, points, box, rel=1e-9, exact_arith=True):
    """Every face length equals the independent clipping of the cells (and no face
    of positive length is missing from the edges)."""
    areas, faces = voronoi_oracle(points, box, exact_arith)
    scale = math.sqrt((box[2] - box[0]) * (box[3] - box[1]))
    np.testing.assert_allclose(vor.areas, areas, rtol=1e-9, atol=1e-12 * scale**2)
    edges = {(int(a), int(b)): k for k, (a, b) in enumerate(vor.edges)}
    for (a, b), length in faces.items():
        assert (a, b) in edges, f"face {a}-{b} of length {length} is not an edge"
    for (a, b), k in edges.items():
        assert vor.face_lengths[k] == pytest.approx(
            faces.get((a, b), 0.0), rel=rel, abs=1e-12 * scale
        ), f"face {a}-{b}"


# ------------------------------------------------------------ scale: underflow, overflow


@pytest.mark.parametrize("scale", [1e-80, 1e-90, 1e-160, 1e-200, 1e-300, 1e80, 1e300])
def test_delaunay_at_extreme_scales_is_exactly_delaunay(scale):
    """Was: a Rust panic at 1e-80 (index out of bounds), a non-Delaunay result that
    passed ``sanity_check`` below 1e-81, "all 50 points are collinear" at 1e-200."""
    pts = np.random.default_rng(4).random((80, 2)) * scale
    tri = pdf.Delaunay(pts)
    tri.sanity_check()
    check_delaunay(pts, tri.simplices)


def test_delaunay_power_of_two_scales_give_identical_triangles():
    pts = np.random.default_rng(5).random((300, 2))
    ref = pdf.Delaunay(pts).simplices
    for k in (-1000, -600, -270, 250, 600, 1000):
        np.testing.assert_array_equal(pdf.Delaunay(pts * 2.0**k).simplices, ref)


@pytest.mark.parametrize("scale", [1e-80, 1e-86, 1e-120, 1e80, 1e120])
def test_voronoi_at_extreme_scales_matches_clipping(scale):
    """Was: a panic at 1e-80 and wrong areas from ~1e-86."""
    pts = np.random.default_rng(4).random((40, 2)) * scale
    box = (0.0, 0.0, scale, scale)
    vor = pdf.Voronoi(pts, box=box)
    assert vor.areas.sum() == pytest.approx(scale * scale, rel=1e-12)
    assert_faces_match_clipping(vor, pts, box)


@pytest.mark.parametrize("e", [-400, -300, 300, 400])
def test_unbounded_voronoi_diagram_commutes_with_power_of_two_scaling(e):
    """Was: at 2^-300 and 2^-400 the scipy-form diagram had one vertex (every incircle
    test underflowed to "cocircular", so all triangles merged), at 2^400 its vertices
    were NaN and inf (the circumcentres overflowed), while the cells were right."""
    pts = np.random.default_rng(4).random((40, 2))
    s = 2.0**e
    unit = pdf.Voronoi(pts, box=(0.0, 0.0, 1.0, 1.0))
    scaled = pdf.Voronoi(pts * s, box=(0.0, 0.0, s, s))
    np.testing.assert_allclose(scaled.vertices / s, unit.vertices, rtol=1e-14, atol=1e-15)
    np.testing.assert_array_equal(scaled.ridge_points, unit.ridge_points)
    np.testing.assert_array_equal(scaled.ridge_vertices, unit.ridge_vertices)
    assert scaled.regions == unit.regions


def test_voronoi_cells_below_the_double_range_raise():
    """At 1e-160 the cell areas (~1e-322) are subnormal: a clear error naming a cell."""
    pts = np.random.default_rng(4).random((80, 2)) * 1e-160
    with pytest.raises(ValueError, match="area of cell"):
        pdf.Voronoi(pts, box=(0.0, 0.0, 1e-160, 1e-160))
    with pytest.raises(ValueError, match="area of cell"):
        pdf.Voronoi(np.random.default_rng(1).random((20, 2)) * 1e200, box=(0, 0, 1e200, 1e200))


def test_fem_laplacian_at_1e_80_is_the_rescaled_unit_operator():
    pts = np.random.default_rng(4).random((80, 2))
    unit = pdf.laplacian(pts, "fem-lumped").toarray()
    small = pdf.laplacian(pts * 2.0**-266, "fem-lumped").toarray()
    np.testing.assert_array_equal(small, unit * 2.0**532)
    tiny = pdf.laplacian(pts * 1e-80, "fem-lumped")
    assert np.isfinite(tiny.data).all()
    np.testing.assert_allclose(tiny.toarray() * 1e-160, unit, rtol=1e-9, atol=1e-9)


def test_fem_and_covolume_below_the_double_range_raise():
    pts = np.random.default_rng(4).random((80, 2)) * 1e-160
    with pytest.raises(ValueError, match="triangle"):
        pdf.laplacian(pts, "fem-lumped")
    with pytest.raises(ValueError, match="area of cell"):
        pdf.laplacian(pts, "covolume", box=(0.0, 0.0, 1e-160, 1e-160))


@pytest.mark.parametrize("op", ["gradient", "divergence"])
def test_fem_gradient_below_1e_154_raises_the_range_error_not_a_collinear_claim(op):
    """Was (long fuzz, seeds 1203 and 1361): "all 11 points are collinear" for random
    points at 1e-235: the collinearity pre-check of the FEM mesh took its orientations
    on the raw coordinates, whose products underflow. The orientations are now exact at
    every scale; where the triangle areas themselves leave the double range the error
    says so and names the triangle."""
    pts = np.random.default_rng(7).random((40, 2))
    build = getattr(pdf, op)
    unit = [m.toarray() for m in build(pts, "fem")]
    small = [m.toarray() for m in build(pts * 2.0**-500, "fem")]
    for u, t in zip(unit, small, strict=True):
        np.testing.assert_allclose(t * 2.0**-500, u, rtol=1e-13, atol=1e-13 * np.abs(u).max())
    with pytest.raises(ValueError, match=r"triangle \d+ .* leave the range") as err:
        build(pts * 2.0**-780, "fem")
    assert "collinear" not in str(err.value)


def test_3d_hull_of_a_flat_set_is_a_named_geometry_error():
    """Was (long fuzz, seed 975): scipy's ``QhullError`` ("initial simplex is flat")
    from the default boundary of a 3D SPH operator on coplanar points."""
    t = np.linspace(0.0, 1.0, 35)
    flat = np.c_[t, 2.0 * t, np.random.default_rng(0).random(35)]  # the plane y = 2x
    with pytest.raises(pdf.GeometryError, match="points: the 35 points span no volume"):
        pdf.laplacian(flat, "sph")
    assert pdf.laplacian(flat, "sph", boundary="none").shape == (35, 35)


def test_covolume_laplacian_at_1e_112_is_the_rescaled_unit_operator():
    """Was (long fuzz, seed 113007): every entry inf at 1e-112, though the weights
    (~1e224) are representable: ``A_ab / (r_ab V_a)`` formed the product ``r_ab V_a``
    (~1e-340), which underflows."""
    pts = np.random.default_rng(5).random((60, 2))
    s = 2.0**-372
    unit = pdf.laplacian(pts, "covolume", box=(0.0, 0.0, 1.0, 1.0)).toarray()
    tiny = pdf.laplacian(pts * s, "covolume", box=(0.0, 0.0, s, s)).toarray()
    assert np.isfinite(tiny).all()
    np.testing.assert_allclose(tiny * s * s, unit, rtol=1e-12, atol=1e-12 * np.abs(unit).max())


FIXTURES = Path(__file__).parent / "fixtures"


def test_periodic_cells_of_a_small_period_far_from_the_origin_tile_it():
    """Was (long fuzz, seed 119881): a 4 x 4 grid in a period 2e-6 wide at x = 1 gave
    sum V_a off by 5.6e-11 of the period's area: the ghost images q + L were formed at
    the size of the coordinates (ulp(1) / 2e-6 ~ 1e-10 of the period). The dual is now
    built relative to the period's corner."""
    f = np.load(FIXTURES / "fuzz_periodic_offset_box.npz")
    box = tuple(f["box"])
    vor = pdf.Voronoi(f["points"], closure="periodic", box=box)
    area = (box[2] - box[0]) * (box[3] - box[1])
    assert vor.areas.sum() == pytest.approx(area, rel=1e-12, abs=0)
    # face midpoints are back in the caller's coordinates, inside or next to the period
    lo, hi = np.array(box[:2]), np.array(box[2:])
    assert ((vor.face_midpoints > lo - (hi - lo)) & (vor.face_midpoints < hi + (hi - lo))).all()


def test_a_sliver_cell_below_the_clipping_round_off_is_an_error_not_a_negative_area():
    """Was (long fuzz, seed 130923): a rotated 9 x 9 grid 1e-26 wide in the corner of a
    unit box; cell 77 is a sliver of area 2.1e-44 (exact clipping), computed -4.3e-53:
    its vertices carry the round-off of clipping it out of a box 1e26 times larger."""
    f = np.load(FIXTURES / "fuzz_voronoi_sliver.npz")
    with pytest.raises(ValueError, match=r"cell of point 77 has a computed area .* < 0"):
        pdf.Voronoi(f["points"], box=tuple(f["box"]))
    # the same cloud in a box of its own size is fine
    p = f["points"]
    own = (0.0, 0.0, 2.0 * p.max(), 2.0 * p.max())
    vor = pdf.Voronoi(p, box=own)
    assert (vor.areas > 0).all()
    assert vor.areas.sum() == pytest.approx(own[2] * own[3], rel=1e-12)


def test_maxent_derivatives_outside_the_double_range_raise_naming_the_particle():
    """Was (long fuzz, seed 139174): the SME Laplacian of a cloud at 1e-158 returned
    inf entries (they scale as 1/h^2 ~ 1e316)."""
    pts = pdf.layout("random", 200, 2, seed=3)
    s = 2.0**-525  # ~1.4e-158, exact: the scaled offsets y/h are the same bits
    small = pts.points * s
    with pytest.raises(ValueError, match=r"particle \d+ has h = .*1/h\^2"):
        pdf.laplacian(small, "sme", boundary=pts.boundary, on_failure="drop")
    with pytest.raises(ValueError, match=r"particle \d+ has h = .*1/h\^2"):
        # (long fuzz, seed 240165: its Galerkin form, K/m ~ 1/h^2, returned inf entries)
        pdf.laplacian(small, "sme-galerkin", boundary=pts.boundary, on_failure="drop")
    # first derivatives (1/h ~ 1e159) are representable, and are the rescaled ones
    g_unit = pdf.gradient(pts.points, "sme", boundary=pts.boundary, on_failure="drop")
    g = pdf.gradient(small, "sme", boundary=pts.boundary, on_failure="drop")
    for u, t in zip(g_unit, g, strict=True):
        np.testing.assert_allclose(t.toarray() * s, u.toarray(), rtol=1e-13, atol=0)


@pytest.mark.parametrize("scale", [1e-160, 1e-299])
def test_fem_full_below_the_double_range_raises_at_build_like_fem_lumped(scale):
    """Was (long fuzz, seed 223970): 1D fem-full at 1e-299 was built and raised "matrix
    is singular" only at ``L @ f``; at 1e-160 ``L @ 1`` returned 1e306 instead of 0."""
    x = np.sort(np.random.default_rng(1).random(8)) * scale
    with pytest.raises(ValueError, match="too flat"):
        pdf.laplacian(x, "fem-lumped")
    with pytest.raises(ValueError, match=r"fem-full Laplacian's scale at node \d+ .* too flat"):
        pdf.laplacian(x, "fem-full")
    # where the scale is representable the two agree on constants (annihilated)
    L = pdf.laplacian(np.sort(np.random.default_rng(1).random(8)) * 1e-150, "fem-full")
    assert np.abs(L @ np.ones(8)).max() <= 1e-12 * np.abs(L.toarray()).max()


def test_subnormal_coordinate_is_rejected_naming_the_point():
    """Was: a collinear "triangle" returned without an error (its own sanity check
    failed)."""
    with pytest.raises(ValueError, match=r"points\[0\]"):
        pdf.Delaunay([[0, 5e-324], [0.2, 0.2], [0.4, 0.4], [0.6, 0.6], [0.8, 0.8]])


# ------------------------------------------------------------ Voronoi faces and areas


def test_voronoi_face_between_non_neighbours_is_zero():
    """Was: edge (0, 3) got a face of length 9.0 although cells 1 and 2 lie between
    (nearly collinear hull points: a float circumcentre on the wrong side)."""
    pts = np.array(
        [[0, 0], [-1e-9, 1], [-2e-9, 2], [-3.0000000000000004e-9, 3], [2.9999999985, 1.500000003]]
    )
    box = (-3, -3, 6, 6)
    vor = pdf.Voronoi(pts, box=box)
    k = {(int(a), int(b)): i for i, (a, b) in enumerate(vor.edges)}[(0, 3)]
    assert vor.face_lengths[k] == 0.0
    assert vor.areas.sum() == pytest.approx(81.0, rel=1e-12)
    assert_faces_match_clipping(vor, pts, box)
    # the covolume Laplacian inherits the faces: no coupling 0-3
    lap = pdf.laplacian(pts, "covolume", box=box).toarray()
    assert lap[0, 3] == 0.0 and lap[3, 0] == 0.0


@pytest.mark.parametrize("seed", range(2))
def test_voronoi_nearly_collinear_walls_match_clipping(seed):
    """Tank walls: points on slightly perturbed straight lines plus an interior."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.05, 0.95, 12)
    eps = 10.0 ** rng.uniform(-16, -8, size=(4, 12)) * rng.choice([-1, 1], size=(4, 12))
    walls = np.concatenate(
        [
            np.column_stack([0.01 + eps[0], t]),
            np.column_stack([0.99 + eps[1], t]),
            np.column_stack([t, 0.01 + eps[2]]),
            np.column_stack([t, 0.99 + eps[3] * t]),
        ]
    )
    pts = np.vstack([walls, 0.1 + 0.8 * rng.random((15, 2))])
    box = (0.0, 0.0, 1.0, 1.0)
    vor = pdf.Voronoi(pts, box=box)
    assert vor.areas.sum() == pytest.approx(1.0, rel=1e-12)
    assert_faces_match_clipping(vor, pts, box, exact_arith=False)


def test_voronoi_near_duplicate_keeps_the_area_sum():
    """Was: a fifth point one ulp from the first gave sum V_a = 1.00033 for the unit box
    (a circumcentre from `e - d` of two rounded differences)."""
    pts = np.array(
        [
            [0.2986961328189226, 0.6719948779563594],
            [0.1995154439682133, 0.9421131105064978],
            [0.36511016824482856, 0.10549527957022953],
            [0.6291081515397092, 0.9271545530678674],
            [np.nextafter(0.2986961328189226, 1.0), 0.6719948779563594],
        ]
    )
    vor = pdf.Voronoi(pts)
    assert abs(vor.areas.sum() - 1.0) < 1e-12
    assert_faces_match_clipping(vor, pts, (0.0, 0.0, 1.0, 1.0))
    rng = np.random.default_rng(8)
    for _ in range(20):
        p = rng.random((6, 2))
        p[5] = [np.nextafter(p[0, 0], 2.0), p[0, 1]]
        assert abs(pdf.Voronoi(p).areas.sum() - 1.0) < 1e-12


# ------------------------------------------------------------ aborts and hangs


def test_knn_with_huge_k_raises_memory_error_instead_of_aborting():
    """Was: "memory allocation of 160000000000 bytes failed" (process abort)."""
    code = """
        import numpy as np, partdiff as pdf
        try:
            pdf.KDTree(np.random.rand(20, 2)).query(np.zeros((20, 2)), k=10**9)
        except MemoryError as e:
            print("MemoryError", e)
        d, i = pdf.KDTree(np.random.rand(20, 2)).query(np.zeros((3, 2)), k=25)
        assert d.shape == (3, 25) and np.isinf(d[:, 20:]).all() and (i[:, 20:] == 20).all()
        print("padded")
    """
    rc, out, err = run_isolated(code, memory_mb=4096)
    assert rc == 0, err
    assert "MemoryError" in out and "padded" in out


def _radius_lists_too_large(n, memory_mb, timeout):
    code = f"""
        import numpy as np, partdiff as pdf
        p = np.zeros(({n}, 2))
        try:
            pdf.KDTree(p).query_radius(p, 0.0)
        except MemoryError as e:
            print("MemoryError", e)
    """
    rc, out, err = run_isolated(code, timeout=timeout, memory_mb=memory_mb)
    assert rc == 0, err
    assert "MemoryError" in out


def test_radius_lists_too_large_raise_memory_error_instead_of_aborting():
    """Was: an abort for coincident points with r = 0 (n^2 neighbours that do not fit):
    now a MemoryError (here 2.2e4 points, 1.9 GB of int32 under a 1.5 GB limit)."""
    _radius_lists_too_large(22_000, 1536, 60)


@pytest.mark.slow
def test_radius_lists_of_60000_coincident_points_raise_memory_error():
    """The fuzz find itself: 60 000 coincident points, 3.6e9 neighbours (14 GB)."""
    _radius_lists_too_large(60_000, 3072, 300)


def test_periodic_box_of_width_1e_300_is_rejected_at_once():
    """Was: an abort (an isotropic ghost margin of 1e153 periods of width 2e-300)."""
    code = """
        import partdiff as pdf
        try:
            pdf.Voronoi([[0.0, 0.5]], closure="periodic", box=(-1e-300, 0.4999995, 1e-300, 0.5000005))
        except ValueError as e:
            print("ValueError", e)
    """
    rc, out, err = run_isolated(code, timeout=60)
    assert rc == 0, err
    assert "ValueError" in out and "box" in out


@pytest.mark.parametrize("method", ["voronoi", "covolume"])
def test_elongated_periodic_box_finishes(method):
    """Was: a hang (the ghost margin doubled without bound) at aspect ratio 1e5."""
    code = f"""
        import numpy as np, partdiff as pdf
        pts = np.random.default_rng(0).random((10, 2)) * [1, 1e-5]
        try:
            if "{method}" == "voronoi":
                pdf.Voronoi(pts, closure="periodic", box=(0, 0, 1, 1e-5))
            else:
                pdf.laplacian(pts, "covolume", closure="periodic", box=(0, 0, 1, 1e-5))
            print("done")
        except ValueError as e:
            print("ValueError", e)
    """
    rc, out, err = run_isolated(code, timeout=60)
    assert rc == 0, err
    assert "done" in out or ("ValueError" in out and "elongated" in out)


def test_elongated_periodic_box_is_exact_where_it_succeeds():
    """Per-axis ghost margins: an aspect ratio of 100 works, and the cells equal the
    clipping of the tiling (the images of all points in a 3 x 9 window)."""
    rng = np.random.default_rng(3)
    lx, ly = 1.0, 0.01
    pts = rng.random((30, 2)) * [lx, ly]
    vor = pdf.Voronoi(pts, closure="periodic", box=(0, 0, lx, ly))
    assert vor.areas.sum() == pytest.approx(lx * ly, rel=1e-12)
    shifts = [(i * lx, j * ly) for i in (-1, 0, 1) for j in range(-4, 5)]
    tiling = np.concatenate([pts + s for s in shifts])
    centre = shifts.index((0.0, 0.0)) * len(pts)
    far = (-lx, -5 * ly, 2 * lx, 6 * ly)
    for a in range(0, len(pts), 7):
        from fuzz.oracles import clip_cell, polygon_area

        poly, _ = clip_cell(tiling, centre + a, far, exact_arith=False)
        assert vor.areas[a] == pytest.approx(float(polygon_area(poly)), rel=1e-9)


# ------------------------------------------------------------ FEM on slivers


@pytest.mark.parametrize("angle", [1e-12, 1e-9, 1e-6, 1e-3, 0.1, math.pi / 6])
def test_fem_divgrad_on_a_rotated_ring_is_finite(angle):
    """Was: NaN on interior rows (a sliver of three ring points with float area 0)."""
    c = pdf.layout("regular", 400, 2)
    rot = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
    p = (c.points - 0.5) @ rot.T + 0.5
    for method in ("fem-divgrad", "fem-lumped"):
        lap = pdf.laplacian(p, method, boundary=c.boundary)
        assert np.isfinite(lap.data).all(), method
        # consistency on linear fields at the interior rows (zero row sums, exact x)
        f = p[:, 0] - 2 * p[:, 1]
        interior = ~c.boundary
        assert np.abs((lap @ f)[interior]).max() < 1e-6 * np.abs(lap.data).max()


def test_fem_lumped_on_a_sliver_matches_the_exact_assembly():
    """Was: +-inf (the float area of a nearly flat triangle was 0)."""
    pts = np.array([[0, 0.1], [0.3, 0.19], [0.7, 0.31], [0.8, 0.33999999999999997]])
    lap = pdf.laplacian(pts, "fem-lumped", boundary="none")  # every row, hull ones too
    tri = pdf.Delaunay(pts).simplices
    np.testing.assert_allclose(lap.toarray(), fem_lumped_oracle(pts, tri), rtol=1e-9)


def test_fem_full_on_a_sliver_is_built_and_applies():
    """Was: "matrix is singular" only at ``L @ f``; now the mass system is sound (exact
    areas) and a singular one is reported at construction."""
    pts = np.array([[0, 0.1], [0.3, 0.19], [0.7, 0.31], [0.8, 0.33999999999999997]])
    lap = pdf.laplacian(pts, "fem-full", boundary="none")  # every row, hull ones too
    f = np.array([1.0, -2.0, 0.5, 3.0])
    stiff, mass = lap.stiffness.toarray(), lap.mass.toarray()
    np.testing.assert_allclose(lap @ f, np.linalg.solve(mass, stiff @ f), rtol=1e-6)


# ------------------------------------------------------------ kd-tree range


def test_knn_with_coordinates_at_1e300_reports_every_neighbour():
    """Was: existing neighbours reported missing (inf, n) since d^2 overflowed."""
    data = [[0, 0], [1e300, 0], [0, 2e300]]
    d, i = pdf.KDTree(data).query([0, 0], k=3)
    assert i.tolist() == [0, 1, 2]
    assert d.tolist() == [0.0, 1e300, 2e300]


@pytest.mark.parametrize("scale", [1e-300, 1e-200, 1e-160, 1e160, 1e300])
def test_knn_and_local_h_at_extreme_scales_match_hypot_brute_force(scale):
    """Was: all distances 0 at 1e-300 (d^2 underflowed), local_h 0 or inf."""
    rng = np.random.default_rng(9)
    data = rng.random((60, 2)) * scale
    queries = np.vstack([data[:10], rng.random((10, 2)) * scale])
    tree = pdf.KDTree(data)
    d, i = tree.query(queries, k=5)
    for q, dq, iq in zip(queries, d, i, strict=True):
        dd, ii = knn_oracle(data, q, 5)
        assert iq.tolist() == ii
        np.testing.assert_allclose(dq, dd, rtol=1e-15)
    h = pdf.local_h(data, k=3)
    for a in range(len(data)):
        dd, _ = knn_oracle(data, data[a], 4)
        assert h[a] == pytest.approx(dd[3], rel=1e-15)
    # radius lists: the same points as the hypot brute force
    r = 0.2 * scale
    indptr, idx = tree.query_radius(queries, r)
    for a, q in enumerate(queries):
        want = [j for j, p in enumerate(data) if math.hypot(*(q - p)) <= r]
        assert sorted(idx[indptr[a] : indptr[a + 1]].tolist()) == want


def test_far_and_tiny_queries_are_answered_exactly():
    """Queries outside the tree's overflow-free band use the hypot scan."""
    data = np.random.default_rng(2).random((50, 2))
    tree = pdf.KDTree(data)
    for q in ([1e200, -3e199], [1e-300, 0.5], [0.0, 1e-320]):
        d, i = tree.query(q, k=4)
        dd, ii = knn_oracle(data, q, 4)
        assert i.tolist() == ii
        np.testing.assert_allclose(d, dd, rtol=1e-15)
    _, idx = tree.query_radius([[1e200, 0.0]], 2e200)
    assert idx.tolist() == list(range(50))


@pytest.mark.parametrize("e", [-700, -400, 400, 700])
def test_minkowski_periodic_and_pair_searches_commute_with_power_of_two_scaling(e):
    """The Minkowski, periodic and pair searches (scipy parity) run in the tree's exact
    frame (stored points at 2^-700 are rescaled, queries and radii must be too). A
    power-of-two scale is exact: every answer must be the unit-scale one, scaled.

    Was, for p = 3 and 7.5 at 2^±400 (inside the band where the frame is the identity):
    ``|t|^p`` overflowed to inf or underflowed to 0, so every distance tied; the reduced
    distances of a general p now carry a unit taken from the data's extent."""
    rng = np.random.default_rng(4)
    data = rng.random((80, 2))
    q = rng.random((15, 2))
    s = 2.0**e
    unit, big = pdf.KDTree(data), pdf.KDTree(data * s)
    for p in (1.0, 3.0, 7.5, np.inf):
        d0, i0 = unit.query(q, k=4, p=p)
        d1, i1 = big.query(q * s, k=4, p=p)
        assert i1.tolist() == i0.tolist(), p
        np.testing.assert_allclose(d1 / s, d0, rtol=1e-12)
        got = big.query_ball_point(q * s, 0.2 * s, p=p)
        assert [sorted(r) for r in got] == [sorted(r) for r in unit.query_ball_point(q, 0.2, p=p)]
    # approximate kNN obeys its bound; pairs, sparse distances, pair counts
    d0, _ = unit.query(q, k=3)
    d1, _ = big.query(q * s, k=3, eps=0.5)
    assert (d1 / s <= 1.5 * d0 * (1 + 1e-12)).all()
    assert big.query_pairs(0.1 * s) == unit.query_pairs(0.1)
    other0, other1 = pdf.KDTree(q), pdf.KDTree(q * s)
    m0 = unit.sparse_distance_matrix(other0, 0.3, output_type="dict")
    m1 = big.sparse_distance_matrix(other1, 0.3 * s, output_type="dict")
    assert m1.keys() == m0.keys()
    np.testing.assert_allclose([m1[k] / s for k in m0], list(m0.values()), rtol=1e-12)
    radii = [0.05, 0.1, 0.4]
    assert (
        big.count_neighbors(other1, [r * s for r in radii]).tolist()
        == unit.count_neighbors(other0, radii).tolist()
    )
    # periodic: data in [0, L) at the same scale
    per0 = pdf.KDTree(data, boxsize=1.0)
    per1 = pdf.KDTree(data * s, boxsize=s)
    d0, i0 = per0.query(q, k=5)
    d1, i1 = per1.query(q * s, k=5)
    assert i1.tolist() == i0.tolist()
    np.testing.assert_allclose(d1 / s, d0, rtol=1e-12)


def test_two_trees_at_scales_too_far_apart_are_rejected():
    a, b = pdf.KDTree([[1.0, 0.0], [0.0, 1.0]]), pdf.KDTree([[1e-200, 0.0], [0.0, 1e-200]])
    with pytest.raises(ValueError, match="scales"):
        a.sparse_distance_matrix(b, 1.0)
    with pytest.raises(ValueError, match="scales"):
        a.count_neighbors(b, 1.0)


def test_kdtree_of_coordinates_spanning_2_900_is_rejected():
    with pytest.raises(ValueError, match=r"points\[1\]"):
        pdf.KDTree([[1e300, 0.0], [1e-300, 0.0]])


# ------------------------------------------------------------ input types and values


@pytest.mark.parametrize(
    "build",
    [
        lambda x: pdf.KDTree(x),
        lambda x: pdf.Delaunay(x),
        lambda x: pdf.Voronoi(x),
        lambda x: pdf.local_h(x),
        lambda x: pdf.laplacian(x, "fem-lumped"),
    ],
)
@pytest.mark.parametrize(
    "bad",
    [
        np.array([[0.1 + 5j, 0.2], [0.3, 0.4], [0.5, 0.9], [0.7, 0.1]] * 4),
        np.array([[0.1, 0.2], [0.3, None], [0.5, 0.9], [0.7, 0.1]] * 4, dtype=object),
        np.array([["0.1", "0.2"]] * 16),
    ],
)
def test_complex_object_and_string_points_raise_type_error(build, bad):
    """Was: complex input cast to its real part with only a NumPy warning."""
    with pytest.raises(TypeError, match="points"):
        build(bad)


def test_complex_queries_and_radii_raise_type_error():
    tree = pdf.KDTree([[1.0], [2.0]])
    with pytest.raises(TypeError, match="x"):
        tree.query([[1 + 100j]])
    with pytest.raises(TypeError, match="r"):
        tree.query_radius([[1.0]], 1 + 1j)
    with pytest.raises(TypeError, match="xi"):
        pdf.Delaunay([[0, 0], [1, 0], [0, 1]]).find_simplex([[0.1 + 1j, 0.1]])


@pytest.mark.parametrize(
    ("opts", "name"),
    [({"h": 1e300}, "h"), ({"h": 1e-300}, "h"), ({"eta": 1e300}, "eta"), ({"h": 1j}, "h")],
)
@pytest.mark.parametrize("method", ["sph", "sph-direct"])
def test_sph_parameters_that_overflow_the_kernel_raise(opts, name, method):
    """Was: NaN matrices for h = 1e300, eta = 1e300, h = 1e-300."""
    pts = np.random.default_rng(0).random((50, 2))
    with pytest.raises((ValueError, TypeError), match=name):
        pdf.laplacian(pts, method, **opts)


def test_sph_at_moderate_scales_still_works():
    pts = np.random.default_rng(0).random((200, 2))
    ref = pdf.laplacian(pts, "sph").toarray()
    scaled = pdf.laplacian(pts * 2.0**-40, "sph").toarray()
    np.testing.assert_allclose(scaled * 2.0**-80, ref, rtol=1e-12, atol=1e-9)


def test_diagnostics_reject_complex_and_non_square_operators():
    """Was: complex or non-square matrices accepted (returning 0)."""
    with pytest.raises(TypeError, match="op"):
        pdf.symmetry_defect(np.eye(3) * 1j)
    with pytest.raises(TypeError, match="op"):
        pdf.max_symmetric_eigenvalue(sp.csr_array(np.eye(3) * (1 + 1j)))
    with pytest.raises(ValueError, match="square"):
        pdf.max_symmetric_eigenvalue(np.ones((2, 3)))
    with pytest.raises(ValueError, match="square"):
        pdf.symmetry_defect(sp.csr_array(np.ones((3, 2))))
    with pytest.raises(ValueError, match="non-finite"):
        pdf.symmetry_defect(np.array([[1.0, np.nan], [0.0, 1.0]]))
    pts = np.random.default_rng(0).random((10, 2))
    with pytest.raises(ValueError, match=r"\(10, 10\)"):
        pdf.consistency_residuals(np.eye(9), pts)
    with pytest.raises(TypeError, match="op"):
        pdf.consistency_residuals(np.eye(10) * 1j, pts)


# ------------------------------------------------------------ messages name the argument


def test_huge_integer_arguments_name_the_argument():
    """Was: "int too big to convert" (from the Rust boundary)."""
    pts = np.random.default_rng(0).random((20, 2))
    tree = pdf.KDTree(pts, leafsize=10**30)  # a leaf larger than the set: one leaf
    assert tree.query(pts[0], k=1)[1] == 0
    with pytest.raises(MemoryError, match="k="):
        tree.query(pts[:2], k=10**30)
    with pytest.raises(ValueError, match="k="):
        pdf.local_h(pts, k=10**30)
    with pytest.raises(ValueError, match="workers"):
        tree.query(pts, k=2, workers=10**30)


def test_duplicate_and_collinear_messages_name_points_and_indices():
    """Was: "points 36 and 36 are duplicates" (an underflowed spacing in SPH) and "all
    50 points are collinear" for non-collinear points at 1e-200."""
    p = np.random.default_rng(0).random((50, 2))
    p[36] = p[5]
    with pytest.raises(pdf.GeometryError, match="points 5 and 36"):
        pdf.Delaunay(p)
    pdf.Delaunay(np.random.default_rng(0).random((50, 2)) * 1e-200).sanity_check()
    with pytest.raises(pdf.GeometryError, match="points"):
        pdf.Delaunay([[0, 0], [1, 1], [2, 2]])
    q = np.random.default_rng(1).random((30, 2)) * 1e-60
    h = pdf.local_h(q)
    assert (h > 0).all()
