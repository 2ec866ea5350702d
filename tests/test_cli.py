"""The ``partdiff`` command: demo, convergence and bench run end to end on small inputs."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from partdiff.cli import main


def test_demo_writes_figures_tables_and_exponents(tmp_path, capsys):
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--sizes", "100,400", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "Fitted exponents" in text and "| laplacian | sin2d | sme | random |" in text
    for name in ("geometry.png", "laplacians2d.png", "laplacians2d.csv", "laplacians2d.json"):
        assert (out / name).stat().st_size > 500, name
    doc = json.loads((out / "laplacians2d.json").read_text())
    methods = {r["method"] for r in doc["table"]}
    assert {"fem-lumped", "fem-full", "covolume", "sph", "sme", "lme"} <= methods


def test_convergence_command_and_module_entry_point(tmp_path):
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "partdiff",
            "convergence",
            "--study",
            "fem1d",
            "--sizes",
            "20,40",
            "--seeds",
            "0",
            "--layouts",
            "regular",
            "--out",
            str(tmp_path),
            "--quiet",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "| laplacian | sin1d | fem-lumped | regular |" in r.stdout
    assert (tmp_path / "fem1d_exponents.md").exists()


def test_bad_arguments_exit_with_a_message(capsys):
    assert main(["convergence", "--study", "fem1d", "--sizes", "1", "--quiet"]) == 2
    assert "sizes must be >= 2" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["convergence", "--study", "nope"])


def test_bench_prints_ratios_against_scipy(capsys):
    from partdiff.bench import main as bench_main

    # every part but the full convergence sweep (~10 s per worker)
    parts = ("kdtree", "delaunay", "fem", "sme", "operators")
    assert bench_main(sizes=[3000], repeat=1, parts=parts) == 0
    text = capsys.readouterr().out
    assert "Delaunay vs scipy (Qhull)" in text and "particles/s" in text and "MB" in text
