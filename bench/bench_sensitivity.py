"""Sampled-loop margins, measured-response margins and the exact Ms, against python-control."""

from __future__ import annotations

import warnings
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from _harness import Figure, paired_times_s


def _per_loop(
    ours: Callable[[Any], object],
    loops: Sequence[Any],
    theirs: Callable[[Any], object],
    systems: Sequence[Any],
    note: str,
) -> Figure:
    """Time ``ours`` on ``loops`` against ``theirs`` on the same loops as ``systems``.

    The figure is s/loop, named after the engine timed (``verify.<engine>_per_loop_s``).
    """
    ours_s, base_s = paired_times_s(
        lambda: [ours(x) for x in loops], lambda: [theirs(x) for x in systems], repeat=3
    )
    n = len(loops)
    name = f"verify.{getattr(ours, '__name__', 'engine')}_per_loop_s"
    return Figure(name, ours_s / n, "s/loop", base_s / n, base_s / ours_s, note)


def _discrete() -> Figure:
    import control

    from motorloop.verify.sampled import DiscreteLoop, discrete_margins

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        systems = [
            control.tf([2], [1, 3, 2, 0]).sample(1e-2),
            control.tf([2], [1, 3, 3, 1]).sample(0.1),
            control.tf([1.1 * 4 * np.pi**2], [1, 0.8 * np.pi, 4 * np.pi**2]).sample(0.05),
            control.tf([0.04798, 0.0464], [1, -1.81, 0.9048], 0.1),
        ]
        loops = [DiscreteLoop.from_control(s) for s in systems]
        note = (
            "GM, PM, DM (s, samples), every crossover to Nyquist, exact stability; baseline: "
            "control.stability_margins on the same 4 discrete loops (gh-465, gh-523, MATLAB)"
        )
        return _per_loop(discrete_margins, loops, control.stability_margins, systems, note)


def _frd() -> Figure:
    import control

    from motorloop.verify.frd import MeasuredLoop, frd_margins

    omega = np.logspace(-2, 2, 200)
    s = control.tf("s")
    systems = [control.tf([1], [1, 2, 3, 4]), 0.01 * (10 - s) / (2 + s) / (1 + s)]
    loops, frds = [], []
    for system in systems:
        mag, phase, w = system.frequency_response(omega)
        loops.append(MeasuredLoop(w, 20 * np.log10(mag), np.degrees(phase), 0.0))
        frds.append(control.frd(system, omega))
    note = (
        "200 exact points, Bode interpolation, GM/PM/DM/Ms/Mt; baseline: "
        "control.stability_margins on FrequencyResponseData (spline)"
    )
    return _per_loop(frd_margins, loops, control.stability_margins, frds, note)


def _ms_engine() -> Figure:
    import control

    from motorloop.verify.rational import RationalLoop
    from motorloop.verify.sensitivity import sensitivity_peaks

    rng = np.random.default_rng(1)
    params = [(rng.uniform(5, 30), rng.uniform(10, 60), rng.uniform(0.2, 2), rng.uniform(5, 80))]
    params += [(rng.uniform(5, 30), rng.uniform(10, 60), rng.uniform(0.2, 2), rng.uniform(5, 80))]
    loops = [RationalLoop((k1 / z * k0 * a, k1 * k0 * a), (1.0, a, 0.0)) for k0, a, k1, z in params]
    systems = [control.tf(list(x.num), list(x.den)) for x in loops]
    note = (
        "Ms, Mt and their frequencies (dense grid + Brent); baseline: "
        "control.stability_margins (its sm and ws), delay-free lab loops"
    )
    return _per_loop(sensitivity_peaks, loops, control.stability_margins, systems, note)


def run() -> list[Figure]:
    return [_discrete(), _frd(), _ms_engine()]  # vectorised Ms: bench_verify
