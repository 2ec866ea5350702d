"""partdiff.io: every file is read back with meshio and compared exactly."""

from __future__ import annotations

import os

import meshio
import numpy as np
import pytest

from partdiff import Delaunay, Voronoi
from partdiff.io import write_delaunay, write_mesh, write_points, write_voronoi

FORMATS = ["vtu", "xdmf"]


def _pad3(p):
    return np.hstack([p, np.zeros((len(p), 3 - p.shape[1]))])


@pytest.mark.parametrize("fmt", FORMATS)
def test_points_round_trip(tmp_path, fmt):
    rng = np.random.default_rng(1)
    pts = rng.random((37, 2))
    rho = rng.random(37)
    vel = rng.random((37, 2))
    path = tmp_path / f"cloud.{fmt}"
    write_points(path, pts, rho=rho, vel=vel, tag=np.arange(37))
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points, _pad3(pts))
    np.testing.assert_array_equal(m.point_data["rho"], rho)
    np.testing.assert_array_equal(m.point_data["vel"], vel)
    np.testing.assert_array_equal(m.point_data["tag"], np.arange(37))
    assert [c.type for c in m.cells] == ["vertex"]
    np.testing.assert_array_equal(m.cells[0].data.ravel(), np.arange(37))
    # only the target (and an XDMF's HDF5 companion) is left: no temporary files
    names = sorted(os.listdir(tmp_path))
    assert names == (["cloud.h5", "cloud.xdmf"] if fmt == "xdmf" else ["cloud.vtu"])


@pytest.mark.parametrize("fmt", FORMATS)
def test_delaunay_round_trip(tmp_path, fmt):
    rng = np.random.default_rng(2)
    pts = rng.random((80, 2))
    tri = Delaunay(pts)
    u = np.sin(pts[:, 0])
    path = tmp_path / f"mesh.{fmt}"
    write_delaunay(path, tri, u=u)
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points, _pad3(pts))
    assert [c.type for c in m.cells] == ["triangle"]
    np.testing.assert_array_equal(m.cells[0].data, tri.simplices)
    np.testing.assert_array_equal(m.point_data["u"], u)


@pytest.mark.parametrize("fmt", FORMATS)
@pytest.mark.parametrize("closure", ["box", "periodic"])
def test_voronoi_round_trip(tmp_path, fmt, closure):
    rng = np.random.default_rng(3)
    pts = rng.random((120, 2))
    vor = Voronoi(pts, closure=closure)
    p = rng.random(120)
    path = tmp_path / f"cells.{fmt}"
    write_voronoi(path, vor, pressure=p)
    m = meshio.read(path)
    indptr, verts = vor.cells
    np.testing.assert_array_equal(m.points, _pad3(verts))
    cell = np.concatenate(m.cell_data["cell"])
    area = np.concatenate(m.cell_data["area"])
    pres = np.concatenate(m.cell_data["pressure"])
    np.testing.assert_array_equal(area, vor.areas[cell])
    np.testing.assert_array_equal(pres, p[cell])
    if fmt == "vtu":
        # true polygons: every cell once, with its own vertices in order
        assert {c.type for c in m.cells} == {"polygon"}
        assert sorted(cell.tolist()) == list(range(120))
        for block, ids in zip(m.cells, m.cell_data["cell"], strict=True):
            for row, a in zip(block.data, ids, strict=True):
                np.testing.assert_array_equal(row, np.arange(indptr[a], indptr[a + 1]))
    else:
        # fans of triangles: k - 2 per cell, covering the cell's area exactly
        assert [c.type for c in m.cells] == ["triangle"]
        np.testing.assert_array_equal(np.bincount(cell, minlength=120), np.diff(indptr) - 2)
        t = m.points[m.cells[0].data][:, :, :2]
        e1, e2 = t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]
        tri_area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
        assert (tri_area > 0).all()
        np.testing.assert_allclose(np.bincount(cell, weights=tri_area), vor.areas, rtol=1e-12)


def test_write_failing_midway_keeps_the_old_file(tmp_path, monkeypatch):
    path = tmp_path / "c.vtu"
    write_points(path, np.zeros((3, 2)), a=np.ones(3))
    before = path.read_bytes()

    def broken(filename, mesh, **kw):
        with open(filename, "wb") as f:
            f.write(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(meshio, "write", broken)
    with pytest.raises(OSError, match="disk full"):
        write_points(path, np.zeros((3, 2)), a=np.zeros(3))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["c.vtu"]


def test_write_mesh_general_and_atomic(tmp_path):
    pts = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [0.0, 1.0, 0.5]])
    path = tmp_path / "quad.vtu"
    write_mesh(path, pts, polygons=[[0, 1, 2, 3]], cell_data={"id": [7]}, point_data={"z": pts[:, 2]})
    m = meshio.read(path)
    np.testing.assert_array_equal(m.points, pts)
    np.testing.assert_array_equal(m.cells[0].data, [[0, 1, 2, 3]])
    np.testing.assert_array_equal(m.cell_data["id"][0], [7])
    # a failing write leaves the old file untouched and no temporary files behind
    before = path.read_bytes()
    with pytest.raises(ValueError, match="point_data 'bad' must have 4 rows"):
        write_mesh(path, pts, point_data={"bad": np.zeros(3)})
    with pytest.raises(ValueError, match="vertex indices"):
        write_mesh(path, pts, triangles=[[0, 1, 9]])
    with pytest.raises(ValueError, match="at least 3 vertices"):
        write_mesh(path, pts, polygons=[[0, 1]])
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["quad.vtu"]
    with pytest.raises(TypeError, match="partdiff Voronoi"):
        write_voronoi(tmp_path / "x.vtu", object())
    with pytest.raises(FileNotFoundError, match="does not exist"):
        write_points(tmp_path / "missing" / "x.vtu", pts)
