"""The certificate of the closed-form optimum: KKT and the vectorised margins.

A closed-form answer (:mod:`motorloop.optimize.closed_form`) is used only if

* KKT holds: the binding specs' multipliers solve grad f + sum mu_i grad g_i = 0 with
  mu_i >= 0 (complex-step gradients of the very constraints the NLP has), so no feasible
  direction improves k1; at most two specs bind (more is degenerate: the NLP decides);
* the figures of :func:`motorloop.verify.fast.pi_loop_margins` (with the semantics'
  delays) meet PM, HF and the delay, and GM holds with room: the closed form has no GM
  bound, so a binding GM is not certified;
* the answer is inside the NLP's bounds (|log| < 25) and was interior to the search grid.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motorloop.optimize.closed_form_one import ACTIVE_TOL, KKT_TOL, constraints, kkt_one
from motorloop.optimize.encode import LOG_BOUND

__all__ = ["ClosedFormArrays", "certify", "certify_one", "gm_holds"]

#: How far (dB) below the GM spec the grid's best point may be and still be worth polishing.
_GM_SCREEN_DB = 1.0


@dataclass(frozen=True, slots=True)
class ClosedFormArrays:
    """The closed-form optimum per design (normalised units: kappa = k0 k1/a, zeta = z/a)."""

    log_kappa: np.ndarray
    """log of k0 k1/a (nan where not certified)."""
    log_zeta: np.ndarray
    """log of z/a (nan where not certified)."""
    certified: np.ndarray
    """Where the answer passed every check (else: use the NLP)."""
    active: np.ndarray
    """(4, n) booleans: which specs (SPEC_NAMES order) bind."""
    multipliers: np.ndarray
    """(4, n) KKT multipliers of the specs (0 where not binding)."""


def _constraints(log_kappa, log_zeta, q):  # noqa: ANN001, ANN202
    """(pm, hf, delay, z_min) constraint values g >= 0 of arrays (complex-step safe)."""
    return constraints(log_kappa, log_zeta, q, np)


def certify_one(log_kappa: float, log_zeta: float, x: float, q, one: dict, *, margins: bool = True):  # noqa: ANN001, ANN201, E501
    """:func:`certify` of one design, its KKT system in Python (:func:`kkt_one`)."""
    certified, active, mu = kkt_one(log_kappa, log_zeta, one)
    ok = np.array([certified and math.isfinite(x)])
    lk, lz = np.array([log_kappa]), np.array([log_zeta])
    if margins:
        ok &= _margins_meet(lk, lz, q, ok)
    spec_active = np.array(active)[:, None]
    spec_mu = np.array(mu)[:, None]
    nan = np.where(ok, 0.0, np.nan)
    return ClosedFormArrays(lk + nan, lz + nan, ok, spec_active, spec_mu)


def certify(log_kappa, log_zeta, x, q, inside, *, margins: bool = True) -> ClosedFormArrays:  # noqa: ANN001
    """Return the candidates (normalised logs, crossovers ``x``) with their certificate.

    ``q`` holds each design's normalised specs and delays, ``inside`` where the
    candidate was interior to the search grid; rows that fail any check are nan.
    ``margins=False`` leaves the margins to a caller that checks the figures itself.
    """
    n = log_kappa.size
    if not np.any(inside):  # nothing to certify: every row goes to the NLP
        nan, none = np.full(n, np.nan), np.zeros((4, n))
        return ClosedFormArrays(nan, nan.copy(), np.zeros(n, bool), none.astype(bool), none)
    with np.errstate(all="ignore"):
        g = np.array(_constraints(log_kappa, log_zeta, q))
        step = 1e-30
        grads = []
        for dk, dz in ((step, 0.0), (0.0, step)):
            shifted = _constraints(log_kappa + 1j * dk, log_zeta + 1j * dz, q)
            grads.append(np.array([np.imag(s) / step for s in shifted]))
    grad = np.stack(grads, axis=-1)  # (4 constraints, n, 2)
    scale = np.maximum(1.0, np.abs(g))
    active = np.abs(g) <= ACTIVE_TOL * scale
    mu, kkt = _kkt(active, -grad)
    feasible = np.all(g >= -1e-10 * scale, axis=0)
    bounded = (np.abs(log_kappa) < LOG_BOUND - 1e-6) & (np.abs(log_zeta) < LOG_BOUND - 1e-6)
    ok = inside & kkt & feasible & bounded & np.isfinite(x)
    if margins:
        ok &= _margins_meet(log_kappa, log_zeta, q, ok)
    spec_active = np.array([active[0], active[1], active[2], np.zeros(n, bool)])
    spec_mu = np.where(spec_active, np.concatenate([mu[:3], np.zeros((1, n))]), 0.0)
    nan = np.where(ok, 0.0, np.nan)
    return ClosedFormArrays(log_kappa + nan, log_zeta + nan, ok, spec_active, spec_mu)


def gm_holds(log_kappa, log_zeta, q) -> np.ndarray:  # noqa: ANN001
    """Where GM (with the margins' delay) holds at a design; a screen before the roots.

    Near the optimum GM changes little, so a grid point that already misses it means the
    closed form's answer would too, and the NLP answers without the root finds' cost.
    """
    from motorloop.verify.fast import pi_loop_margins

    held = np.ones(log_kappa.shape, bool)
    idx = np.flatnonzero((q["t_pm"] > 0) & np.isfinite(log_kappa))
    if idx.size:
        with np.errstate(all="ignore"):
            gm = pi_loop_margins(
                1.0, 1.0, np.exp(log_kappa[idx]), np.exp(log_zeta[idx]), q["t_pm"][idx]
            ).gain_margin_db
        held[idx] = gm >= 20.0 * q["log_gm"][idx] / np.log(10.0) - _GM_SCREEN_DB
    return held


def _kkt(active: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Solve (1, 0) = sum mu_i v_i over the one or two active constraints, mu >= 0.

    For max log kappa with g >= 0, v_i = -grad g_i. Returns (mu (4, n), certified);
    no active constraint, or more than two, is not certified (the NLP decides).
    """
    n = active.shape[1]
    rows = np.arange(n)
    count = active.sum(axis=0)
    order = np.argsort(~active, axis=0, kind="stable")
    va, vb = v[order[0], rows], v[order[1], rows]  # (n, 2)
    with np.errstate(all="ignore"):
        one = va[:, 0] / np.einsum("ij,ij->i", va, va)
        miss_one = np.maximum(np.abs(1.0 - one * va[:, 0]), np.abs(one * va[:, 1]))
        det = va[:, 0] * vb[:, 1] - va[:, 1] * vb[:, 0]
        mu_a, mu_b = vb[:, 1] / det, -va[:, 1] / det
    mu = np.zeros(active.shape)
    first = np.where(count == 1, one, mu_a)
    second = np.where(count == 2, mu_b, 0.0)
    mu[order[0], rows] = first
    mu[order[1], rows] = np.where(count == 2, second, mu[order[1], rows])
    ok = np.where(count == 1, miss_one <= KKT_TOL, (count == 2) & np.isfinite(det) & (det != 0))
    ok &= (first >= -KKT_TOL) & (second >= -KKT_TOL) & np.isfinite(first) & np.isfinite(second)
    return mu, ok


def _margins_meet(log_kappa, log_zeta, q, ok) -> np.ndarray:  # noqa: ANN001
    """Return where the margin engine's vectorised figures (normalised loop) meet every spec."""
    from motorloop.verify.fast import pi_loop_margins

    idx = np.flatnonzero(ok)
    met = np.zeros(ok.shape, bool)
    if idx.size == 0:
        return met
    kappa, zeta = np.exp(log_kappa[idx]), np.exp(log_zeta[idx])
    sub = {key: val[idx] for key, val in q.items()}
    # The margins' delay is T_pm for PM and GM alike (encode's plant_row); the delay
    # spec is an extra delay T_stab - T_pm that the loop tolerates.
    with np.errstate(all="ignore"):
        margins = pi_loop_margins(1.0, 1.0, kappa, zeta, sub["t_pm"], hf_factor=sub["h"])
    tol = 1e-7
    pm_ok = margins.phase_margin_deg >= np.degrees(sub["phi"]) - tol
    # GM is outside the closed form: it must hold with room to spare, never bind.
    gm_ok = margins.gain_margin_db >= 20.0 * sub["log_gm"] / np.log(10.0) + 1e-6
    stab_ok = margins.delay_margin_s >= (sub["t_stab"] - sub["t_pm"]) * (1 - tol)
    hf_ok = margins.hf_gain_db <= 20.0 * np.log10(sub["eps"]) + tol
    met[idx] = pm_ok & gm_ok & stab_ok & hf_ok
    return met
