"""partdiff compare-schemes: its derived measures against exact answers, and the files
it writes."""

import math

import pytest

from partdiff.sim import compare


def test_exponent_of_an_exact_power_law_and_its_failed_points():
    ns = [10, 20, 40]
    assert compare._exponent(ns, [0.3 * n**-1.5 for n in ns]) == pytest.approx(1.5, abs=1e-12)
    # signs do not matter (|error|); a failed run is left out; one point gives no fit
    assert compare._exponent(ns, [-2.0 / 10, math.nan, 2.0 / 40]) == pytest.approx(1.0, abs=1e-12)
    assert math.isnan(compare._exponent(ns, [0.1, math.nan, math.nan]))


@pytest.mark.parametrize(
    ("sph", "voronoi", "larger", "want"),
    [
        (0.01, -0.02, False, "SPH"),
        (-0.05, 0.01, False, "Voronoi-FEM"),
        (0.0100, 0.0105, False, "even"),
        (math.nan, 0.3, False, "Voronoi-FEM"),
        (math.nan, math.nan, False, "—"),
        (2.0, 1.0, True, "SPH"),
        (1.0, 1.05, True, "even"),
    ],
)
def test_the_more_accurate_scheme(sph, voronoi, larger, want):
    assert compare._better({"sph": sph, "voronoi": voronoi}, larger=larger) == want


@pytest.mark.parametrize(
    ("values", "larger", "want"),
    [
        ((0.05, 0.02, 0.01), False, "Voronoi-SME"),
        ((0.05, 0.0100, -0.0105), False, "even"),  # the best two within 10 %
        ((0.01, 0.02, math.nan), False, "SPH"),
        ((math.nan, math.nan, 0.3), False, "Voronoi-SME"),
        ((1.0, 2.5, 2.0), True, "Voronoi-FEM"),
        ((1.0, 2.0, 1.95), True, "even"),
    ],
)
def test_the_most_accurate_of_three_schemes(values, larger, want):
    row = dict(zip(("sph", "voronoi", "voronoi-sme"), values, strict=True))
    assert compare._better(row, larger=larger) == want


def test_sizes_are_checked_and_normalised():
    assert compare._sizes({"taylor-green": 30})["taylor-green"] == (30,)
    assert compare._sizes({"dam-break": [40, 20, 40]})["dam-break"] == (20, 40)
    with pytest.raises(ValueError, match="unknown case"):
        compare._sizes({"custom": 4})
    with pytest.raises(ValueError, match="integers >= 1"):
        compare._sizes({"dam-break": (0, 4)})


def test_main_writes_the_table_and_its_figures(tmp_path):
    out = tmp_path / "cmp" / "c.md"
    sizes = {"hydrostatic": 4, "taylor-green": (10, 12), "poiseuille": 4, "periodic-box": 8,
             "dam-break": (4, 6)}
    assert compare.main(str(out), sizes, tg_t_end=0.02, box_t_end=0.01,
                        dam_T_end=0.3) == str(out)
    text = out.read_text(encoding="utf-8")
    for piece in ("| taylor-green | 10, 12 |", "convergence exponent", "| dam-break | 4, 6 |",
                  "Which scheme wins where", "(c-dam-break.png)", "(c-taylor-green.png)"):
        assert piece in text, piece
    # every table row has the header's eleven cells (pipes inside a measure are escaped)
    rows = [ln for ln in text.splitlines() if ln.startswith("| ")]
    assert all(ln.replace("\\|", "").count("|") == 12 for ln in rows), rows
    assert "Voronoi-SME" in rows[0]
    for png in ("c-dam-break.png", "c-taylor-green.png"):
        assert (out.parent / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
