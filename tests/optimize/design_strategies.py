"""Hypothesis strategies for the max-k1 design's plants and spec sets (both semantics)."""

from __future__ import annotations

from hypothesis import strategies as st

from motorloop.model import FirstOrderPlant
from motorloop.specs import Specs


def _delay(high_s: float, min_delay_s: float) -> st.SearchStrategy[float]:
    if min_delay_s == 0.0:
        return st.floats(0.0, high_s)
    return st.one_of(st.just(0.0), st.floats(min_delay_s, high_s))


def spec_sets(min_delay_s: float = 0.0) -> st.SearchStrategy[Specs]:
    """Specs over the lab's ranges; a tolerated delay is 0 or at least ``min_delay_s``."""
    return st.builds(
        Specs,
        pm_deg=st.floats(30.0, 88.0),
        hf_gain_db=st.floats(-25.0, 10.0),
        hf_factor=st.floats(3.0, 30.0),
        delay_s=_delay(0.05, min_delay_s),
        gm_db=st.floats(3.0, 30.0),
        semantics=st.sampled_from(["lab", "robust"]),
    )


def plants(min_delay_s: float = 0.0) -> st.SearchStrategy[FirstOrderPlant]:
    """First-order plants; a dead time is 0 or at least ``min_delay_s``."""
    return st.builds(
        FirstOrderPlant,
        k0=st.floats(0.1, 100.0),
        a=st.floats(0.5, 200.0),
        delay_s=st.one_of(st.just(0.0), _delay(0.01, min_delay_s)),
    )
