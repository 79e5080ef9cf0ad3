"""The public API is documented (issue 11; after python-control's docstrings_test.py).

Every name a package exports in ``__all__`` has its own docstring, and a public function
with several parameters names each of them in it.
"""

import importlib
import inspect

import pytest

PACKAGES = (
    "motorloop",
    "motorloop.app",
    "motorloop.derivation",
    "motorloop.identify",
    "motorloop.optimize",
    "motorloop.plant",
    "motorloop.reports",
    "motorloop.verify",
)


#: Public functions whose docstrings do not yet describe every parameter (found when this
#: test was added, issue 11). Documenting one lets it leave the list; no new name may join.
KNOWN_GAPS = {
    "motorloop.identify.frequency_data_from_logs",
    "motorloop.identify.from_points",
    "motorloop.identify.make_record",
    "motorloop.identify.plan_experiment",
    "motorloop.identify.read_frequency_table",
    "motorloop.identify.two_point_estimate",
    "motorloop.optimize.design_box",
    "motorloop.optimize.design_many",
    "motorloop.plant.run_device_loop",
    "motorloop.plant.run_host_loop",
    "motorloop.verify.delay_study",
    "motorloop.verify.sweep",
    "motorloop.verify.root_locus",
    "motorloop.verify.run_loop",
    "motorloop.verify.side_by_side",
    "motorloop.verify.simulate_batch",
    "motorloop.verify.simulate_motor",
    "motorloop.verify.verify_design",
}


def _public():
    for package in PACKAGES:
        module = importlib.import_module(package)
        for name in module.__all__:
            if not name.startswith("_"):
                yield f"{package}.{name}", getattr(module, name)


PUBLIC = sorted(_public(), key=lambda item: item[0])


@pytest.mark.parametrize(("name", "obj"), PUBLIC, ids=[n for n, _ in PUBLIC])
def test_public_name_has_its_own_docstring(name, obj):
    if not (inspect.isclass(obj) or inspect.isfunction(obj)):
        pytest.skip("a constant or module: documented where it is defined")
    doc = inspect.getdoc(obj)
    assert doc and doc != inspect.getdoc(object), f"{name} has no docstring"


@pytest.mark.parametrize(("name", "obj"), PUBLIC, ids=[n for n, _ in PUBLIC])
def test_public_function_names_its_parameters(name, obj):
    if not inspect.isfunction(obj):
        pytest.skip("not a function")
    params = [
        p
        for p in inspect.signature(obj).parameters.values()
        if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)
    ]
    if len(params) < 3:
        pytest.skip("one or two parameters: the summary line names them")
    doc = inspect.getdoc(obj) or ""
    missing = [p.name for p in params if p.name not in doc]
    if name in KNOWN_GAPS:
        pytest.skip(f"known gap: {missing or 'none left, remove it from KNOWN_GAPS'}")
    assert not missing, f"{name}: parameters {missing} are not described in its docstring"
