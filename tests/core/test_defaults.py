"""Every consumer asks the one default design question (docs/conventions.md).

Each test builds the question from a consumer's own entry point (its parser, its
config, its outcome) and compares it with ``DEFAULT_QUESTION``: a consumer that picks
another default, or goes back to its own copy, fails here.
"""

import json
from types import SimpleNamespace

import pytest
from numpy.testing import assert_allclose

from motorloop.cli import build_parser, main
from motorloop.defaults import (
    CONTROLLER_SAMPLE_PERIOD_S,
    DEFAULT_QUESTION,
    DESIGN_SAFETY,
    DesignQuestion,
    design_question,
)
from motorloop.errors import ParameterError
from motorloop.loopdelay import ImplementationDelay
from motorloop.model import FirstOrderPlant
from motorloop.specs import Specs

PLANT = FirstOrderPlant(2.5, 5.0)


def _args(*argv: str):
    return build_parser(argv[0]).parse_args(list(argv))


def test_the_default_is_the_reports_copy():
    # The report's copy was right (a sampled PI at 1 ms, 1 % slack): see conventions.md.
    assert DEFAULT_QUESTION.safety == DESIGN_SAFETY == 0.01
    assert_allclose(DEFAULT_QUESTION.implementation.total_s, 1.5 * CONTROLLER_SAMPLE_PERIOD_S)
    assert DEFAULT_QUESTION.box == "model"


def test_design_asks_the_default_question():
    from motorloop.optimize.cli_design import design_question_of

    assert design_question_of(_args("design", "--k0", "2.5", "--a", "5")) == DEFAULT_QUESTION


def test_design_flags_ask_another_question_and_the_output_names_it(capsys, tmp_path):
    from motorloop.optimize.cli_design import design_question_of

    argv = ["design", "--k0", "2.5", "--a", "5", "--safety", "0", "--implementation-delay", "0"]
    asked = design_question_of(_args(*argv))
    assert asked.safety == 0.0 and asked.implementation.total_s == 0.0
    assert main([*argv, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["question"] == asked.describe()
    out = tmp_path / "d.json"
    assert main(["design", "--k0", "2.5", "--a", "5", "-o", str(out)]) == 0
    assert f"question: {DEFAULT_QUESTION.describe()}" in capsys.readouterr().out
    written = json.loads(out.read_text())
    assert written["implementation_delay"] == DEFAULT_QUESTION.implementation.to_dict()
    assert_allclose(written["plant"]["delay_s"], DEFAULT_QUESTION.implementation.total_s)


def test_a_model_files_implementation_delay_is_the_question(tmp_path):
    from motorloop.optimize.cli_design import design_question_of

    model = tmp_path / "m.json"
    stated = ImplementationDelay(5e-3)
    model.write_text(json.dumps({"k0": 2.5, "a": 5.0, "implementation_delay": stated.to_dict()}))
    asked = design_question_of(_args("design", "--model", str(model)))
    assert asked.implementation == stated and asked.safety == DEFAULT_QUESTION.safety


def test_verify_reads_the_default_delay_when_the_design_file_states_none(tmp_path):
    from motorloop.verify.cli_verify import verify_question_of

    design = tmp_path / "d.json"
    design.write_text(json.dumps({"controller": {"k1": 1.0, "z": 5.0}}))
    asked = verify_question_of(_args("verify", "--model", "m.json", "--design", str(design)))
    assert asked.implementation == DEFAULT_QUESTION.implementation
    assert asked.box == DEFAULT_QUESTION.box


def test_studio_optimise_asks_the_default_question():
    from motorloop.optimize.design import design_pi
    from motorloop.studio.designs import optimise

    outcome = optimise(PLANT, Specs())
    impl = DEFAULT_QUESTION.implementation
    expected = design_pi(impl.in_loop(PLANT), Specs(), safety=DEFAULT_QUESTION.safety)
    assert outcome.controller == expected.controller
    assert outcome.document["implementation_delay"] == impl.to_dict()
    assert DEFAULT_QUESTION.describe() in outcome.message


def test_fleet_asks_the_default_question():
    from motorloop.fleet.config import FleetConfig
    from motorloop.optimize.cli_design import specs_from_args

    assert FleetConfig().question() == DEFAULT_QUESTION
    _, options = specs_from_args(_args("fleet", "plants.csv", "-o", "out"))
    assert FleetConfig(Specs(), **options).question() == DEFAULT_QUESTION


def test_the_report_asks_the_default_question_at_the_default_period():
    from motorloop.app.pipeline import design_inputs
    from motorloop.app.project import Experiments

    for period in (CONTROLLER_SAMPLE_PERIOD_S, 5e-3):
        experiments = Experiments(sample_period_s=period)
        project = SimpleNamespace(specs=Specs(), experiments=experiments, motor=None)
        inputs = design_inputs(project, SimpleNamespace(plant=PLANT, box=None, facts=None))
        asked = design_question(implementation=inputs.implementation, safety=inputs.safety)
        assert asked == design_question(sample_period_s=period)
    assert design_question(sample_period_s=CONTROLLER_SAMPLE_PERIOD_S) == DEFAULT_QUESTION


@pytest.mark.parametrize("safety", [-0.1, 1.0, True, "0.1"])
def test_a_question_refuses_a_safety_outside_its_range(safety):
    with pytest.raises(ParameterError, match="--safety"):
        DesignQuestion(DEFAULT_QUESTION.implementation, safety)
