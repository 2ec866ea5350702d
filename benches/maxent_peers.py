"""partdiff's max-ent Laplacians against pycompadre's GMLS, in one process.

The cloud is the SME benchmark's: ``n`` random particles in the unit square plus the
boundary ring of docs/definitions.md §4, the Laplacian evaluated at the interior
particles only. Both sides are timed end to end from the points (neighbour search,
per-node solves, the operator); partdiff returns the sparse matrix, pycompadre its
stencil weights (``generateAlphas``), which are then applied once. Accuracy on the
test function f = cos 2πx cos 2πy / (2π)² (∇²f = −2 cos 2πx cos 2πy) is printed
beside the times, so that like is compared with like.

pycompadre (Sandia's Compadre toolkit, GMLS) is not a dependency of partdiff:
``pip install pycompadre`` (it builds from source, a few minutes). Its threads are
Kokkos's (``--threads``); partdiff's are rayon's, set here with ``RAYON_NUM_THREADS``
before the extension loads::

    python benches/maxent_peers.py --n 256000 --threads 2

Prints one line per method: seconds (best of ``--repeat``), particles per second, the
ratio to pycompadre, the median / maximum pointwise error of ∇²f, and for partdiff the
rows it reports as ill-conditioned (kept, flagged in ``info.status``) and the maximum
error without them.
"""

from __future__ import annotations

import argparse
import os
import sys
import time


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=256_000, help="interior particles (default 256000)")
    ap.add_argument("--threads", type=int, default=2, help="threads on both sides (default 2)")
    ap.add_argument("--repeat", type=int, default=3, help="best of this many runs (default 3)")
    args = ap.parse_args()
    os.environ["RAYON_NUM_THREADS"] = str(args.threads)  # before partdiff loads rayon

    import numpy as np

    import partdiff as pdf
    from partdiff.operators.maxent import ILL_CONDITIONED

    try:
        import pycompadre
    except ImportError:
        print("pycompadre is not installed: pip install pycompadre", file=sys.stderr)
        return 1

    cloud = pdf.layout("random", args.n, 2, seed=0)
    x, inner = cloud.points, ~cloud.boundary
    k = 2 * np.pi
    f = np.cos(k * x[:, 0]) * np.cos(k * x[:, 1]) / k**2
    exact = -2.0 * np.cos(k * x[inner, 0]) * np.cos(k * x[inner, 1])
    m = int(inner.sum())

    def best(fn):
        t, out = np.inf, None
        for _ in range(args.repeat):
            s = time.perf_counter()
            out = fn()
            t = min(t, time.perf_counter() - s)
        return t, out

    rows = []
    for method in ("sme", "lme"):
        t, (L, info) = best(
            lambda m_=method: pdf.laplacian(
                x, method=m_, boundary=cloud.boundary, on_failure="drop", return_info=True
            )
        )
        err = np.zeros(len(x))
        err[inner] = np.abs((L @ f)[inner] - exact)
        # rows partdiff reports as ill-conditioned (kept, flagged): their error apart
        flagged = np.zeros(len(x), dtype=bool)
        flagged[np.asarray(info.evaluated)[np.asarray(info.status) == ILL_CONDITIONED]] = True
        rows.append((f"partdiff {method}", t, err[inner], flagged[inner]))

    kp = pycompadre.KokkosParser([f"--kokkos-num-threads={args.threads}"])
    targets = np.ascontiguousarray(x[inner])

    def gmls():
        g = pycompadre.GMLS(2, 2)  # Taylor polynomials of order 2, point samples, QR
        helper = pycompadre.ParticleHelper(g)
        helper.generateKDTree(np.ascontiguousarray(x))
        helper.generateNeighborListsFromKNNSearchAndSet(targets, 2, 2, 1.6)
        g.addTargets(pycompadre.TargetOperation.LaplacianOfScalarPointEvaluation)
        g.generateAlphas(1, False)
        return g, helper

    t, (g, helper) = best(gmls)
    lap = helper.applyStencil(f, pycompadre.TargetOperation.LaplacianOfScalarPointEvaluation)
    rows.append(("pycompadre GMLS order 2", t, np.abs(np.asarray(lap) - exact), np.zeros(m, bool)))
    del g, helper, kp

    t_ref = rows[-1][1]
    print(f"{m} interior particles (+ ring), {args.threads} thread(s), best of {args.repeat}")
    print(
        f"{'method':<26} | {'s':>7} | {'particles/s':>11} | {'vs GMLS':>7} | median err | "
        "max err | flagged rows | max err unflagged"
    )
    for name, t, err, flag in rows:
        print(
            f"{name:<26} | {t:7.3f} | {m / t:11.3g} | {t_ref / t:6.2f}x | "
            f"{np.median(err):10.3g} | {err.max():7.3g} | {int(flag.sum()):12d} | "
            f"{err[~flag].max():.3g}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
