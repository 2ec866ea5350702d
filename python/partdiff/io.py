"""Export of point clouds, Delaunay meshes and Voronoi cells through meshio (VTU, XDMF, ...).

Files open in ParaView and every meshio reader. The format follows the file name
(``.vtu``, ``.xdmf``, anything :func:`meshio.write` knows) unless ``file_format`` says
otherwise. Writes are atomic: the file (and an XDMF file's HDF5 companion) is written
under a temporary directory next to the target and then renamed into place, so a
reader never sees a half-written file and a failed write leaves the old file intact.

* :func:`write_mesh` is the general writer: points, optional cells (triangles,
  polygons of any sizes, ...), point and cell data. The simulation's snapshots use it.
* :func:`write_points` writes a cloud as vertex cells with point data.
* :func:`write_delaunay` writes the triangles of a :class:`~partdiff.Delaunay`.
* :func:`write_voronoi` writes the closed cells of a :class:`~partdiff.Voronoi` as
  polygons with one value per cell.

2-D coordinates are written with a zero third component (VTK stores 3-D points).
meshio's XDMF writer stores only cells of one size per block in a mixed mesh and has no
mixed-size polygons, so in XDMF each polygon is written as the fan of triangles from its
first vertex, every triangle carrying its polygon's cell data and a ``"cell"`` array
(the polygon's index); VTU stores the polygons themselves.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

__all__ = ["write_delaunay", "write_mesh", "write_points", "write_voronoi"]

_POLYGON = "polygon"


def _as_path(path) -> Path:
    try:
        return Path(os.fspath(path))
    except TypeError:
        raise TypeError(f"path must be a str or os.PathLike, got {type(path).__name__}") from None


def _points3(points) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim == 1:
        p = p[:, None]
    if p.ndim != 2 or p.shape[1] not in (1, 2, 3):
        raise ValueError(f"points must have shape (n, d) with d in (1, 2, 3), got {p.shape}")
    if not np.isfinite(p).all():
        raise ValueError("points must be finite")
    if p.shape[1] < 3:
        p = np.hstack([p, np.zeros((p.shape[0], 3 - p.shape[1]))])
    return np.ascontiguousarray(p)


def _data(data: dict, n: int, what: str) -> dict:
    out = {}
    for name, v in (data or {}).items():
        if not isinstance(name, str):
            raise TypeError(f"{what} names must be str, got {name!r}")
        a = np.asarray(v)
        if a.dtype.kind not in "biuf":
            raise TypeError(f"{what} {name!r} must be numeric, got dtype {a.dtype}")
        if a.ndim == 0 or a.shape[0] != n:
            raise ValueError(f"{what} {name!r} must have {n} rows, got shape {a.shape}")
        out[name] = np.ascontiguousarray(a)
    return out


def _polygon_csr(polygons, npoints: int):
    """``(indptr, indices)`` of polygons given as CSR or as a sequence of index lists."""
    if isinstance(polygons, tuple) and len(polygons) == 2:
        indptr = np.asarray(polygons[0], dtype=np.intp)
        indices = np.asarray(polygons[1], dtype=np.intp)
    else:
        rows = [np.asarray(r, dtype=np.intp).reshape(-1) for r in polygons]
        indptr = np.zeros(len(rows) + 1, dtype=np.intp)
        indptr[1:] = np.cumsum([len(r) for r in rows])
        indices = np.concatenate(rows) if rows else np.zeros(0, dtype=np.intp)
    if indptr.ndim != 1 or indptr.size == 0 or indptr[0] != 0 or (np.diff(indptr) < 3).any():
        raise ValueError("polygons must be CSR (indptr, indices) with at least 3 vertices each")
    if indices.shape != (indptr[-1],):
        raise ValueError("polygons: indices must have indptr[-1] entries")
    if indices.size and (indices.min() < 0 or indices.max() >= npoints):
        raise ValueError(f"polygons: vertex indices must lie in [0, {npoints})")
    return indptr, indices


def _polygon_blocks(indptr, indices, cell_data: dict, fan: bool):
    """meshio blocks of the polygons (grouped by size, or fans of triangles) and their data.

    Returns ``(blocks, data)``, ``blocks`` a list of ``(type, (m, k) array)`` and ``data``
    the per-block split of every cell-data array (plus ``"cell"``, the polygon index).
    """
    ncell = indptr.size - 1
    sizes = np.diff(indptr)
    cell = np.arange(ncell, dtype=np.intp)
    if fan:
        # triangle (v0, v_j, v_{j+1}) for j = 1 .. k - 2 of each polygon
        ntri = sizes - 2
        owner = np.repeat(cell, ntri)
        j = np.arange(owner.size) - np.repeat(np.cumsum(ntri) - ntri, ntri) + 1
        start = indptr[owner]
        tris = np.column_stack([indices[start], indices[start + j], indices[start + j + 1]])
        data = {k: [v[owner]] for k, v in cell_data.items()}
        data["cell"] = [owner]
        return [("triangle", tris)], data
    blocks, data = [], {k: [] for k in cell_data}
    data["cell"] = []
    for k in np.unique(sizes):
        sel = np.flatnonzero(sizes == k)
        rows = indices[indptr[sel][:, None] + np.arange(k)[None, :]]
        blocks.append((_POLYGON, rows))
        for name, v in cell_data.items():
            data[name].append(v[sel])
        data["cell"].append(sel)
    return blocks, data


_SUFFIX_FORMAT = {".vtu": "vtu", ".xdmf": "xdmf", ".xmf": "xdmf"}


def _format(path: Path, file_format) -> str | None:
    """meshio's format name (``None``: meshio infers it from the name)."""
    if file_format is not None:
        return str(file_format)
    return _SUFFIX_FORMAT.get(path.suffix.lower())


def _write_atomic(path: Path, mesh, file_format: str | None) -> None:
    """Write under a temporary directory beside ``path`` and rename into place."""
    import meshio

    path = path.resolve()
    if path.is_dir():
        raise ValueError(f"{str(path)!r} is a directory")
    if not path.parent.is_dir():
        raise FileNotFoundError(f"directory {str(path.parent)!r} does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", dir=path.parent))
    try:
        kw = {}
        if file_format == "xdmf":
            kw["data_format"] = "HDF"
        meshio.write(tmp / path.name, mesh, file_format=file_format, **kw)
        main = tmp / path.name
        # companions first (an XDMF file's .h5), the file that references them last
        for f in sorted(tmp.iterdir()):
            if f != main:
                os.replace(f, path.parent / f.name)
        os.replace(main, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def write_mesh(
    path,
    points,
    *,
    triangles=None,
    polygons=None,
    point_data: dict | None = None,
    cell_data: dict | None = None,
    vertices: bool = False,
    file_format: str | None = None,
) -> None:
    """Write points with optional cells and data to ``path`` (atomically).

    Parameters
    ----------
    path : str or os.PathLike
        Target file; the format follows its extension (``.vtu``, ``.xdmf``, ...).
    points : (n, d) array_like
        Coordinates, ``d`` in 1..3 (padded with zeros to 3).
    triangles : (m, 3) array_like of int, optional
        Triangle cells.
    polygons : (indptr, indices) or sequence of index sequences, optional
        Polygon cells of any sizes (>= 3 vertices each).
    point_data : dict of str to (n, ...) array_like, optional
        One row per point.
    cell_data : dict of str to (c, ...) array_like, optional
        One row per cell: per triangle, or per polygon (in the order given). Not with
        both triangles and polygons.
    vertices : bool, optional
        Also write one vertex cell per point (how a bare cloud is shown). Default False;
        a mesh without cells always gets them.
    file_format : str, optional
        meshio's format name, overriding the extension.

    Raises
    ------
    ValueError
        Shapes that do not match, or an unknown format.

    Examples
    --------
    >>> import tempfile, pathlib, meshio
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_mesh(d / "tri.vtu", [[0, 0], [1, 0], [0, 1]], triangles=[[0, 1, 2]],
    ...            point_data={"u": [1.0, 2.0, 3.0]})
    >>> meshio.read(d / "tri.vtu").point_data["u"].tolist()
    [1.0, 2.0, 3.0]
    """
    import meshio

    path = _as_path(path)
    fmt = _format(path, file_format)
    p = _points3(points)
    n = p.shape[0]
    pdata = _data(point_data, n, "point_data")
    cells, cdata = [], {}
    if triangles is not None and polygons is not None and cell_data:
        raise ValueError("cell_data needs a single kind of cells (triangles or polygons)")
    if triangles is not None:
        t = np.asarray(triangles)
        if t.ndim != 2 or t.shape[1] != 3 or (t.size and not np.issubdtype(t.dtype, np.integer)):
            raise ValueError(f"triangles must be an (m, 3) integer array, got {t.shape}")
        t = t.astype(np.intp)
        if t.size and (t.min() < 0 or t.max() >= n):
            raise ValueError(f"triangles: vertex indices must lie in [0, {n})")
        cells.append(("triangle", t))
        cdata = {k: [v] for k, v in _data(cell_data, t.shape[0], "cell_data").items()}
    if polygons is not None:
        indptr, indices = _polygon_csr(polygons, n)
        cd = _data(cell_data, indptr.size - 1, "cell_data")
        blocks, cdata = _polygon_blocks(indptr, indices, cd, fan=fmt == "xdmf")
        cells.extend(blocks)
    if cell_data and not cells:
        raise ValueError("cell_data needs triangles or polygons")
    if vertices or not cells:
        cells.insert(0, ("vertex", np.arange(n, dtype=np.intp)[:, None]))
        cdata = {k: [np.zeros(n, dtype=v[0].dtype)] + v for k, v in cdata.items()}
    mesh = meshio.Mesh(p, cells, point_data=pdata, cell_data=cdata)
    _write_atomic(path, mesh, fmt)


def write_points(path, points, *, file_format: str | None = None, **point_data) -> None:
    """Write a point cloud (one vertex cell per point) with point data.

    Parameters
    ----------
    path : str or os.PathLike
    points : (n, d) array_like
    file_format : str, optional
        meshio's format name, overriding the extension.
    **point_data : (n, ...) array_like
        Named values per point (scalars, vectors, tensors).

    Examples
    --------
    >>> import tempfile, pathlib, meshio, numpy as np
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> write_points(d / "cloud.xdmf", np.zeros((4, 2)), rho=np.arange(4.0))
    >>> meshio.read(d / "cloud.xdmf").point_data["rho"].tolist()
    [0.0, 1.0, 2.0, 3.0]
    """
    write_mesh(path, points, point_data=point_data, vertices=True, file_format=file_format)


def write_delaunay(path, tri, *, file_format: str | None = None, **point_data) -> None:
    """Write the triangles of a :class:`partdiff.Delaunay` with point data.

    Parameters
    ----------
    path : str or os.PathLike
    tri : partdiff.Delaunay
    file_format : str, optional
    **point_data : (N, ...) array_like
        Named values per input point (merged duplicates included).
    """
    from .geometry.delaunay import Delaunay

    if not isinstance(tri, Delaunay):
        raise TypeError(f"tri must be a partdiff Delaunay, got {type(tri).__name__}")
    write_mesh(
        path, tri.points, triangles=tri.simplices, point_data=point_data, file_format=file_format
    )


def write_voronoi(path, vor, *, file_format: str | None = None, **cell_data) -> None:
    """Write the closed cells of a :class:`partdiff.Voronoi` as polygons with cell data.

    Every cell's polygon has its own vertices (``vor.cells``), so the file's points are
    the cell corners. Cell data ``"area"`` (``vor.areas``) is always written, and
    ``"cell"`` is the particle of each polygon (in XDMF of each fan triangle).

    Parameters
    ----------
    path : str or os.PathLike
    vor : partdiff.Voronoi
        With ``closure="box"`` or ``"periodic"``.
    file_format : str, optional
    **cell_data : (N, ...) array_like
        Named values per particle.
    """
    from .geometry.voronoi import Voronoi

    if not isinstance(vor, Voronoi):
        raise TypeError(f"vor must be a partdiff Voronoi, got {type(vor).__name__}")
    indptr, verts = vor.cells
    data = {"area": vor.areas, **cell_data}
    if "cell" in cell_data:
        raise ValueError("'cell' is reserved for the polygon's particle index")
    write_mesh(
        path,
        verts,
        polygons=(indptr, np.arange(verts.shape[0], dtype=np.intp)),
        cell_data=data,
        file_format=file_format,
    )
