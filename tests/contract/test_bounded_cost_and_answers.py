"""Sections 3 and 4 beyond the table: bounded cost, and answers that must be right."""

from __future__ import annotations

import json
import tracemalloc

import numpy as np
import pytest
from numpy.testing import assert_allclose

from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.verify.margin_engine import LISTED_CROSSOVERS, MAX_PHASE_CROSSOVERS, margins
from motorloop.verify.rational import RationalLoop

LAB = RationalLoop.from_pi(PIController(5.0, 40.0), FirstOrderPlant(2.0, 40.0))


def test_margins_json_lists_a_capped_number_of_crossovers_and_counts_the_rest(cli):
    outcome = cli("margins --k0 2 --a 40 --k1 5 --z 40 --dead-time 10 --json")
    assert outcome.code == 0, outcome.err
    payload = json.loads(outcome.out)
    every = margins(LAB.with_delay(10.0)).phase_crossovers
    assert len(every) > LISTED_CROSSOVERS
    assert len(payload["all_phase_crossovers"]) == LISTED_CROSSOVERS
    assert payload["phase_crossovers_left_out"] == len(every) - LISTED_CROSSOVERS
    assert_allclose(
        [c["frequency_rad_s"] for c in payload["all_phase_crossovers"]],
        [c.frequency_rad_s for c in every[:LISTED_CROSSOVERS]],
        rtol=1e-12,
    )


def test_margins_refuse_a_delay_beyond_the_crossover_bound_naming_it():
    # About w_max tau / (2 pi) crossovers lie below the search limit w_max = 10 max|root|
    # + 4 pi/tau; pick tau so that there are twice the bound.
    w_max = 10 * 40.0
    tau = 2 * MAX_PHASE_CROSSOVERS * 2 * np.pi / w_max
    with pytest.raises(ParameterError, match=f"at most {MAX_PHASE_CROSSOVERS}"):
        margins(LAB.with_delay(tau))
    # Just inside the bound the search runs, and finds about as many as predicted.
    found = margins(LAB.with_delay(tau / 4)).phase_crossovers
    assert_allclose(len(found), (w_max + 4 * np.pi / (tau / 4)) * tau / 4 / (2 * np.pi), rtol=0.05)


def test_simulate_stable_flag_is_the_margin_engines_exact_stability(cli):
    exact = margins(LAB)
    assert exact.stable and 0 < exact.delay_margin_s < 1
    for delay, stable in ((0.5 * exact.delay_margin_s, True), (5.0, False)):
        outcome = cli(f"simulate --k0 2 --a 40 --k1 5 --z 40 --dead-time {delay!r} --json")
        payload = json.loads(outcome.out)
        assert payload["stable"] is stable, (delay, payload)
        assert_allclose(
            payload["delay_margin_s"], margins(LAB.with_delay(delay)).delay_margin_s, rtol=1e-12
        )
    # Over a 1 s record the 5 s delay has not acted yet: the record's error is steady (it
    # "converges"), which is why the stable flag does not come from the record; and it is
    # 100 % of the step, so the record has not settled.
    assert payload["converging"] is True and payload["settles"] is False
    assert (
        "has NOT settled" in cli(f"simulate --k0 2 --a 40 --k1 5 --z 40 --dead-time {delay!r}").out
    )


def test_text_tables_are_read_within_a_small_multiple_of_their_size():
    from motorloop.identify.tabular import parse_text_table

    rows = 100_000
    t = np.arange(rows) * 1e-3
    text = "time_s,voltage_v,speed_rad_s\n" + "".join(
        f"{x:.6f},{2.0 if x > 0.1 else 0.0:g},{np.sin(x):.6f}\n" for x in t
    )
    tracemalloc.start()
    table = parse_text_table(text, source="big.csv")
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert_allclose(table.arrays["time_s"], t, rtol=0, atol=1e-9)
    # The float64 columns are 24 bytes a row, the text about 28: the parse must not
    # hold every row's strings at once (that took 15 times the file).
    assert peak < 2 * len(text), (peak, len(text))
