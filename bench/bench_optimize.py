"""Synthesis figures: warm single design, batch rate and cold CLI, against baselines.

Baseline: what a python-control user would write, scipy.optimize.minimize(SLSQP) over
(log k1, log z) with control.stability_margins in the constraints (lab semantics: PM on
the delay-free loop, delay margin = PM / w_c, HF gain from the frequency response).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys

import numpy as np
from _harness import Figure, best_time_s, paired_times_s

from motorloop import FirstOrderPlant, Specs

PLANT = FirstOrderPlant(2.5, 5.0)


def _slsqp_design(plant: FirstOrderPlant, specs: Specs) -> tuple[float, float]:
    import control
    from scipy.optimize import minimize

    G = control.tf([plant.k0 * plant.a], [1, plant.a])
    w_hf = specs.hf_factor * plant.a

    def loop(x):
        k1, z = np.exp(x)
        return control.tf([k1 / z, k1], [1, 0]) * G

    def cons(x):
        L = loop(x)
        try:
            _, pm, _, _, wc, _ = control.stability_margins(L)
        except np.linalg.LinAlgError:
            return np.full(3, -1e3)
        hf = 20 * np.log10(abs(L(1j * w_hf)))
        dm = math.radians(pm) / wc if wc > 0 else math.inf
        return np.array([pm - specs.pm_deg, specs.hf_gain_db - hf, (dm - specs.delay_s) * 100])

    x0 = np.log([plant.a / plant.k0, plant.a])
    res = minimize(
        lambda x: -x[0],
        x0,
        method="SLSQP",
        constraints=[{"type": "ineq", "fun": cons}],
        bounds=[(x0[0] - 6, x0[0] + 6), (x0[1] - 6, x0[1] + 6)],
        options={"ftol": 1e-10, "maxiter": 200},
    )
    return tuple(np.exp(res.x))  # type: ignore[return-value]


def _single() -> list[Figure]:
    from motorloop.optimize import design_pi

    specs = Specs()
    ours = design_pi(PLANT, specs)  # also builds the solver once
    theirs = _slsqp_design(PLANT, specs)
    # Warm: the previous design of a sweep (a plant 2 % off) seeds the solver.
    previous = design_pi(FirstOrderPlant(2.55, 5.1), specs).controller
    # 15 interleaved rounds: a half-millisecond design's best of 5 was seen 2x off on a
    # loaded machine (the same closed form timed 0.52 and 1.12 ms in one run)
    t_warm, t_base = paired_times_s(
        lambda: design_pi(PLANT, specs, warm_start=previous),
        lambda: _slsqp_design(PLANT, specs),
        repeat=15,
        number=3,
    )
    t_full = best_time_s(lambda: design_pi(PLANT, specs), repeat=15, number=3)
    err_base = abs(theirs[0] - ours.k1) / ours.k1
    warm_err = abs(design_pi(PLANT, specs, warm_start=previous).k1 - ours.k1) / ours.k1
    return [
        Figure(
            "optimize.design_warm_s",
            t_warm,
            "s",
            t_base,
            t_base / t_warm,
            f"warm-started from a neighbour, answered by the {ours.method} (k1 err "
            f"{warm_err:.0e}); baseline SLSQP + control.stability_margins (k1 err {err_base:.0e})",
        ),
        Figure(
            "optimize.design_multistart_s",
            t_full,
            "s",
            t_base,
            t_base / t_full,
            f"no warm start: the {ours.method} where it certifies, else the multi-start; "
            "same baseline",
        ),
        *_nlp_single(t_base),
    ]


def _nlp_single(t_base: float) -> list[Figure]:
    """The NLP itself, on a spec set the closed form leaves to it (robust: GM binds)."""
    from motorloop.optimize import design_pi

    specs = Specs(semantics="robust")
    ours = design_pi(PLANT, specs)
    previous = design_pi(FirstOrderPlant(2.55, 5.1), specs).controller
    t_warm = best_time_s(lambda: design_pi(PLANT, specs, warm_start=previous), repeat=5, number=3)
    t_full = best_time_s(lambda: design_pi(PLANT, specs), repeat=5, number=3)
    note = f"robust semantics, binding {'+'.join(ours.binding)}: the {ours.method}; same baseline"
    return [
        Figure("optimize.design_nlp_warm_s", t_warm, "s", t_base, t_base / t_warm, note),
        Figure("optimize.design_nlp_multistart_s", t_full, "s", t_base, t_base / t_full, note),
    ]


def _batch() -> list[Figure]:
    from motorloop.optimize import design_many

    rng = np.random.default_rng(0)
    n = 5000
    plants = [
        FirstOrderPlant(k0, a)
        for k0, a in zip(10 ** rng.uniform(-1, 2, n), 10 ** rng.uniform(0, 2, n), strict=True)
    ]
    design_many(plants[:300])  # build the mapped solver once
    t_batch = best_time_s(lambda: design_many(plants), repeat=3)
    methods = design_many(plants).method
    share = sum(m == "closed form" for m in methods) / n
    sample = plants[:5]
    t_base = best_time_s(lambda: [_slsqp_design(p, Specs()) for p in sample], repeat=2)
    rate, base_rate = n / t_batch, len(sample) / t_base
    return [
        Figure(
            "optimize.batch_designs_per_s",
            rate,
            "designs/s",
            base_rate,
            rate / base_rate,
            f"design_many, 5000 random plants ({share:.0%} by the certified closed form, the "
            "rest by the mapped NLP); baseline SLSQP loop",
        )
    ]


def _cold() -> list[Figure]:
    # A user's install has its bytecode: write it once (PYTHONDONTWRITEBYTECODE, as some
    # shells and CI set, would leave every run compiling motorloop and NumPy from source,
    # about twice the cold time), then time the runs as they are.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}

    def cold(cmd: list[str]) -> float:
        subprocess.run(cmd, check=True, capture_output=True, env=env)
        return best_time_s(lambda: subprocess.run(cmd, check=True, capture_output=True), repeat=5)

    argv = ["design", "--k0", "18.5", "--a", "40", "--json"]
    ours = cold([sys.executable, "-m", "motorloop", *argv])
    bare = cold([sys.executable, "-c", "import numpy"])
    return [
        Figure(
            "optimize.cli_design_cold_s",
            ours,
            "s",
            bare,
            bare / ours,
            "motorloop design --k0 18.5 --a 40 --json, whole process; baseline: "
            "python -c 'import numpy' (target: 0.2 s idle)",
        )
    ]


def run() -> list[Figure]:
    return [*_single(), *_batch(), *_cold()]
