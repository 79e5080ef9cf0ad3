"""A cold command imports what it uses and nothing heavier (``python -X importtime``)."""

import json
import re
import subprocess
import sys

import pytest

#: Packages a cold ``design`` answered by the closed form has no use for.
HEAVY = ("casadi", "control", "matplotlib", "scipy", "sympy", "dask", "distributed", "pyarrow")
#: Modules of motorloop's own that only the NLP path, the reports or the studio need.
NLP_ONLY = (
    "motorloop.optimize.solve",
    "motorloop.optimize.infeasible",
    "motorloop.optimize.warmstart",
    "motorloop.reports",
    "motorloop.studio",
    "motorloop.fleet",
)
#: motorloop's own modules a closed-form design has no use for: the discrete loop's
#: numerics (its parser needs only the rule's names, motorloop.discretisation).
LOOP_ONLY = ("motorloop.discrete_pi", "motorloop.limits", "motorloop.uncertainty_box")


def _imported(*argv: str) -> tuple[set[str], str]:
    run = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "motorloop", *argv],
        capture_output=True,
        text=True,
        check=True,
    )
    names = set(re.findall(r"^import time:\s+\d+ \|\s+\d+ \|\s*(\S+)$", run.stderr, re.M))
    assert names, "no -X importtime output to read"
    return names, run.stdout


def _offenders(names: set[str], banned: tuple[str, ...]) -> list[str]:
    return sorted(n for n in names if any(n == b or n.startswith(b + ".") for b in banned))


def test_a_cold_design_imports_no_numerical_package_when_the_closed_form_answers():
    # The one-design closed form and its certificate are Python floats (optimize/
    # closed_form_one.py, scalar_figures.py): not even NumPy loads.
    names, out = _imported("design", "--k0", "18.5", "--a", "40", "--json")
    assert json.loads(out)["method"] == "closed form"
    assert "motorloop.optimize.closed_form_one" in names  # listed, so the check can see
    assert _offenders(names, ("numpy",) + HEAVY + NLP_ONLY + LOOP_ONLY) == []


def test_a_cold_design_the_closed_form_leaves_to_the_nlp_imports_the_solver():
    # The other side of the check: robust semantics on a delayed loop bind GM, which the
    # closed form does not cover, and the same listing then shows NumPy and CasADi.
    names, out = _imported(
        "design", "--k0", "2.5", "--a", "5", "--dead-time", "0.003", "--semantics", "robust",
        "--json",
    )  # fmt: skip
    assert json.loads(out)["method"] == "nlp"
    assert {"numpy", "casadi"} <= names


@pytest.mark.parametrize("argv", [("--help",), ("design", "--help")])
def test_help_imports_no_numerical_package(argv):
    names, _ = _imported(*argv)
    assert _offenders(names, HEAVY) == []


def test_top_level_help_does_not_import_numpy():
    names, _ = _imported("--help")
    assert "motorloop.cli" in names and _offenders(names, ("numpy",)) == []


def test_design_help_imports_no_numpy_nor_the_discrete_loop():
    """``design --help`` lists the ``--discretisation`` rules without the loop's NumPy."""
    names, out = _imported("design", "--help")
    assert "--discretisation" in out and "motorloop.discretisation" in names
    assert _offenders(names, ("numpy",) + LOOP_ONLY) == []
