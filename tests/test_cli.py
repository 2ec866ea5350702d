"""The ``partdiff`` command: demo, convergence and bench run end to end on small inputs;
every option has help and, where fixed, its choices from the library's registries; bad
values are argparse errors naming the option; the JSON outputs record their provenance."""

from __future__ import annotations

import argparse
import ast
import io
import json
import pathlib
import re
import shlex
import subprocess
import sys

import numpy as np
import pytest
import scipy

import partdiff as pdf
from partdiff import cli
from partdiff.cli import build_parser, main

ROOT = pathlib.Path(__file__).resolve().parents[1]


def _subparsers(parser):
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return action.choices


def _check_provenance(doc, seeds):
    prov = doc["provenance"]
    assert prov["partdiff"] == pdf.__version__
    assert prov["numpy"] == np.__version__ and prov["scipy"] == scipy.__version__
    assert prov["seeds"] == seeds
    return prov


# -- end to end ------------------------------------------------------------------------


def test_demo_writes_figures_tables_and_exponents(tmp_path, capsys, monkeypatch):
    from partdiff import figures

    drawn = []
    real = figures.geometry

    def spy(points, out=None, **kw):
        drawn.append(np.array(points))
        return real(points, out, **kw)

    monkeypatch.setattr(figures, "geometry", spy)
    out = tmp_path / "demo"
    assert main(["demo", "--out", str(out), "--sizes", "100,400", "--seed", "5", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "Fitted exponents" in text and "| laplacian | sin2d | sme | random |" in text
    assert "Pointwise error |L f − ∇²f|" in text and "| sme |" in text
    for name in (
        "geometry.png",
        "laplacians2d.png",
        "laplacians2d.csv",
        "laplacians2d.json",
        "error_map.png",
        "demo.json",
        "dam-break/monitors.csv",
    ):
        assert (out / name).stat().st_size > 500, name
    doc = json.loads((out / "laplacians2d.json").read_text())
    methods = {r["method"] for r in doc["table"]}
    assert {"fem-lumped", "fem-full", "covolume", "sph", "sme", "lme"} <= methods
    # --seed 5 made every random cloud: the geometry picture, the study, the error map
    np.testing.assert_array_equal(drawn[0], np.random.default_rng(5).random((300, 2)))
    assert {r["seed"] for r in doc["table"]} == {5} and doc["study"]["seeds"] == [5]
    _check_provenance(doc, [5])
    demo = json.loads((out / "demo.json").read_text())
    assert demo["seed"] == 5
    _check_provenance(demo, [5])
    em = demo["error_map"]
    assert em["n_interior"] == 1600 and em["methods"] == ["fem-lumped", "sme"]
    ref = figures.error_map(pdf.layout("random", 1600, 2, seed=5), ("fem-lumped", "sme"))
    assert em["stats"] == ref.stats
    assert set(demo["figures"]) == {"geometry", "error_map"}


def test_convergence_command_and_module_entry_point(tmp_path):
    cmd = [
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
    ]
    r = subprocess.run(cmd, capture_output=True, text=True, check=True)
    assert "| laplacian | sin1d | fem-lumped | regular |" in r.stdout
    assert (tmp_path / "fem1d_exponents.md").exists()
    # the study's JSON and every case record hold the versions, the command and the seeds
    prov = _check_provenance(json.loads((tmp_path / "fem1d.json").read_text()), [0])
    assert prov["argv"][1:] == cmd[3:]
    cases = sorted((tmp_path / "cases").rglob("*.json"))
    assert len(cases) == 4
    for p in cases:
        assert _check_provenance(json.loads(p.read_text()), [0])["argv"][1:] == cmd[3:]


def test_convergence_draws_the_error_map_of_the_2d_laplacian_studies(tmp_path, capsys):
    argv = [
        "convergence",
        "--study",
        "maxent2d",
        "--methods",
        "sme,fem-lumped",
        "--sizes",
        "100,400",
        "--seeds",
        "3",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    assert main(argv) == 0
    assert "maxent2d_error_map.png" in capsys.readouterr().out
    assert (tmp_path / "maxent2d_error_map.png").stat().st_size > 1000
    doc = json.loads((tmp_path / "maxent2d_error_map.json").read_text())
    assert doc["n_interior"] == 400 and doc["function"] == "cos2d"
    _check_provenance(doc, [3])
    from partdiff.figures import error_map

    ref = error_map(pdf.layout("random", 400, 2, seed=3), ("fem-lumped", "sme"))
    assert doc["stats"] == ref.stats
    assert main([*argv, "--no-error-map", "--out", str(tmp_path / "b")]) == 0
    assert not (tmp_path / "b" / "maxent2d_error_map.png").exists()


def test_sweep_summary_and_case_records_hold_their_provenance(tmp_path, capsys):
    argv = [
        "sweep",
        "convergence-case",
        "--grid",
        "study=fem1d",
        "--grid",
        "method=fem-full",
        "--grid",
        "layout=random",
        "--grid",
        "n=10",
        "--grid",
        "seed=0,2",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    assert main(argv) == 0
    _check_provenance(json.loads((tmp_path / "summary.json").read_text()), [0, 2])
    records = sorted(tmp_path.glob("*/result.json"))
    seeds = sorted(json.loads(p.read_text())["provenance"]["seeds"][0] for p in records)
    assert seeds == [0, 2]


def test_bench_prints_ratios_against_scipy(capsys):
    from partdiff.bench import main as bench_main

    # every part but the full convergence sweep (~10 s per worker)
    parts = ("kdtree", "delaunay", "fem", "sme", "operators")
    assert bench_main(sizes=[3000], repeat=1, parts=parts) == 0
    text = capsys.readouterr().out
    assert "Delaunay vs scipy (Qhull)" in text and "particles/s" in text and "MB" in text


def test_a_failing_bench_worker_is_a_runtime_error_not_a_traceback():
    from partdiff.bench import main as bench_main

    # below the worker's minimum of 3 points (a Delaunay triangulation needs them)
    with pytest.raises(RuntimeError, match=r"exited with status 2: .*--sizes: must be"):
        bench_main(sizes=[2], repeat=1, parts=("delaunay",))


# -- --version, help, choices, examples ------------------------------------------------


def test_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out == f"partdiff {pdf.__version__}\n"
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", pdf.__version__)


def test_every_option_has_help_and_fixed_sets_are_the_registries():
    from partdiff.convergence import METRICS, STUDIES
    from partdiff.sim.config import DENSITIES, KERNELS, SCHEMES, VISCOUS_OPERATORS
    from partdiff.sim.scenarios import SCENARIOS
    from partdiff.sweeps import SWEEPABLE

    parser = build_parser()
    subs = _subparsers(parser)
    assert set(subs) == {"demo", "convergence", "sweep", "simulate", "compare-schemes", "bench"}
    for name, sp in {"partdiff": parser, **subs}.items():
        for a in sp._actions:
            assert a.help and a.help.strip(), f"{name} {a.option_strings or a.dest} has no help"
    choices = {(n, a.dest): a.choices for n, sp in subs.items() for a in sp._actions}
    assert tuple(choices["convergence", "metric"]) == METRICS
    assert sorted(choices["convergence", "study"]) == sorted(STUDIES)
    assert tuple(choices["simulate", "scheme"]) == SCHEMES
    assert tuple(choices["simulate", "viscous_operator"]) == VISCOUS_OPERATORS
    assert tuple(choices["simulate", "kernel"]) == KERNELS
    assert tuple(choices["simulate", "density"]) == DENSITIES
    assert sorted(choices["simulate", "scenario"]) == sorted([*SCENARIOS, "custom"])
    assert sorted(choices["sweep", "function"]) == sorted(SWEEPABLE)


def _helps(parser):
    yield "partdiff", parser.format_help()
    for name, sp in _subparsers(parser).items():
        yield name, sp.format_help()


def test_help_has_no_rest_markup():
    for name, text in _helps(build_parser()):
        assert "``" not in text, name
        assert not re.search(r":(func|class|meth|mod|attr|data|ref):", text), name


def _examples(text):
    lines = text.split("\nexamples:\n", 1)[1].splitlines()
    return [ln.strip() for ln in lines if ln.startswith("  partdiff")]


def test_every_epilog_example_parses(capsys):
    parser = build_parser()
    for name, text in _helps(parser):
        examples = _examples(text)
        assert len(examples) >= 2, name
        assert examples == list(cli.EXAMPLES[None if name == "partdiff" else name])
        for ex in examples:
            words = shlex.split(ex)
            assert words[0] == "partdiff"
            if words[1:] == ["--version"]:
                with pytest.raises(SystemExit) as exc:
                    parser.parse_args(words[1:])
                assert exc.value.code == 0
                continue
            args = parser.parse_args(words[1:])  # SystemExit(2) on a bad example
            assert args.command == words[1]
    capsys.readouterr()


# -- bad values: argparse errors naming the option --------------------------------------


def _usage_error(argv, capsys, *needles):
    """Exit status 2 (argparse raises SystemExit; the checks after parsing return it),
    the usage and one error line naming the option."""
    try:
        code = main(argv)
    except SystemExit as exc:
        code = exc.code
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("usage: partdiff") and err.count("error:") == 1
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, (argv, err)
    return err


def test_metric_outside_the_registry_is_an_argparse_error(capsys):
    from partdiff.convergence import METRICS

    err = _usage_error(["convergence", "--study", "fem1d", "--metric", "L3"], capsys, "--metric")
    assert all(m in err for m in METRICS)


@pytest.mark.parametrize(
    ("argv", "option", "detail"),
    [
        (["convergence", "--study", "fem1d", "--sizes", "1"], "--sizes", ">= 2"),
        (["convergence", "--study", "fem1d", "--sizes", "0"], "--sizes", ">= 2"),
        (["convergence", "--study", "fem1d", "--sizes", "1e400"], "--sizes", "'1e400'"),
        (["convergence", "--study", "fem1d", "--sizes", "20,x"], "--sizes", "'x'"),
        (["convergence", "--study", "fem1d", "--sizes", "20,,40"], "--sizes", "list"),
        (["convergence", "--study", "fem1d", "--sizes", "20,20"], "--sizes", "repeated"),
        (["convergence", "--study", "fem1d", "--seeds", "-1"], "--seeds", ">= 0"),
        (["convergence", "--study", "fem1d", "--methods", "fem-full,nope"], "--methods", "'nope'"),
        (["convergence", "--study", "graddiv", "--methods", "sme"], "--methods", "graddiv"),
        (["convergence", "--study", "fem1d", "--layouts", "hexagonal"], "--layouts", "random"),
        (["convergence", "--study", "fem1d", "--workers", "0"], "--workers", ">= 1"),
        (["convergence", "--study", "nope"], "--study", "fem1d"),
        (["bench", "--sizes", "0"], "--sizes", ">= 3"),
        (["bench", "--repeat", "0"], "--repeat", ">= 1"),
        (["demo", "--seed", "-2"], "--seed", ">= 0"),
        (["demo", "--sizes", "2.5"], "--sizes", "'2.5'"),
        (["simulate", "dam-break", "--t-end", "-1"], "--t-end", "> 0"),
        (["simulate", "dam-break", "--t-end", "nan"], "--t-end", "finite"),
        (["simulate", "dam-break", "--kernel", "quintic"], "--kernel", "wendland"),
        (["simulate", "dam-break", "--viscous-operator", "fem"], "--viscous-operator", "morris"),
        (["simulate", "custom"], "--particles", "FILE.npz"),
        (["sweep", "convergence-case"], "--grid", "NAME=V1"),
        (["sweep", "convergence-case", "--grid", "n"], "--grid", "NAME=V1"),
        (["compare-schemes", "--size", "nope=3"], "--size", "CASE=N"),
        (["simulate", "taylor-green", "--mach", "0.2"], "--mach", "<= 0.1"),
        (["simulate", "taylor-green", "--mach", "0"], "--mach", "> 0"),
        # a scenario that compare-schemes does not run (it used to be accepted, then ignored)
        (["compare-schemes", "--size", "custom=10"], "--size", "dam-break"),
        (["compare-schemes", "--size", "taylor-green=10,0"], "--size", ">= 1"),
        (["compare-schemes", "--size", "taylor-green="], "--size", "CASE=N"),
    ],
)
def test_bad_values_name_the_option(argv, option, detail, capsys):
    _usage_error(argv, capsys, option, detail)


def test_unwritable_output_folder_is_an_argparse_error(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    bad = str(blocker / "sub")
    _usage_error(["convergence", "--study", "fem1d", "--out", bad], capsys, "--out", "sub")
    _usage_error(["demo", "--out", bad], capsys, "--out")
    _usage_error(["simulate", "dam-break", "--out", bad], capsys, "--out")
    _usage_error(["compare-schemes", "--out", str(tmp_path)], capsys, "--out", "folder")


def test_library_errors_are_one_line_without_traceback(tmp_path, capsys):
    # a grid parameter the function does not take: found by sweep() itself, exit 2
    argv = [
        "sweep",
        "convergence-case",
        "--grid",
        "study=fem1d",
        "--grid",
        "bogus=1",
        "--out",
        str(tmp_path),
        "--quiet",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("partdiff sweep: error: ") and err.count("\n") == 1
    assert "Traceback" not in err


@pytest.mark.parametrize("content", [b"garbage", b"PK\x03\x04garbage", None])
def test_an_unreadable_particles_file_is_one_line_naming_the_option(content, tmp_path, capsys):
    path = tmp_path / "mine.npz"
    if content is None:
        np.save(path, np.zeros((4, 2)))  # an .npy under an .npz name: one array
        path = path.with_name("mine.npz.npy")
    else:
        path.write_bytes(content)
    argv = ["simulate", "custom", "--particles", str(path), "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"partdiff simulate: error: --particles {path}: ")
    assert err.count("\n") == 1 and "Traceback" not in err


# -- progress ---------------------------------------------------------------------------


class _Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


@pytest.mark.parametrize(
    ("tty", "quiet", "shown"), [(True, False, True), (False, False, False), (True, True, False)]
)
def test_progress_bar_has_an_eta_and_only_on_a_terminal(
    tty, quiet, shown, tmp_path, monkeypatch, capsys
):
    stream = _Terminal() if tty else io.StringIO()
    monkeypatch.setattr(sys, "stderr", stream)
    argv = [
        "convergence",
        "--study",
        "fem1d",
        "--sizes",
        "10,20",
        "--seeds",
        "0",
        "--layouts",
        "regular",
        "--methods",
        "fem-full",
        "--out",
        str(tmp_path),
    ]
    assert main(argv + (["--quiet"] if quiet else [])) == 0
    err = stream.getvalue()
    eta = re.search(r"fem1d: 100%.*2/2 \[\d\d:\d\d<\d\d:\d\d", err)  # elapsed<remaining
    assert bool(eta) == shown, err
    if not shown:
        assert "2/2" not in err


# -- README, print ----------------------------------------------------------------------


def test_readme_cli_reference_is_the_parser():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    start, end = "<!-- cli-reference:start -->\n", "<!-- cli-reference:end -->"
    assert start in text and end in text
    block = text.split(start, 1)[1].split(end, 1)[0]
    assert block.strip() == cli.reference_markdown().strip(), (
        "README's CLI reference is out of date: replace it with "
        "python -c 'from partdiff.cli import reference_markdown; print(reference_markdown())'"
    )


#: print() calls the library still has, outside the command line: (file, function)
_PRINTS_LEFT = {
    ("distributed.py", "_announce"),  # stderr fallback when logging is not configured
    ("sim/validation.py", "emit"),  # the validation report script's output
}


class _Prints(ast.NodeVisitor):
    """The innermost function around each ``print(...)`` call of a module."""

    def __init__(self):
        self.stack, self.found = ["<module>"], set()

    def visit_FunctionDef(self, node):
        self.stack.append(node.name)
        self.generic_visit(node)
        self.stack.pop()

    visit_AsyncFunctionDef = visit_FunctionDef

    def visit_Call(self, node):
        if isinstance(node.func, ast.Name) and node.func.id == "print":
            self.found.add(self.stack[-1])
        self.generic_visit(node)


def test_library_code_does_not_print():
    pkg = ROOT / "python" / "partdiff"
    found = set()
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg).as_posix()
        if rel in ("cli.py", "bench.py"):  # the command line's own output
            continue
        v = _Prints()
        v.visit(ast.parse(path.read_text(encoding="utf-8")))
        found |= {(rel, name) for name in v.found}
    assert found == _PRINTS_LEFT
