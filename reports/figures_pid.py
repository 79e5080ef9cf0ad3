"""The PID's figure: the sampled loop's reference step, r → y and r → u, PI beside it."""

from __future__ import annotations

from typing import TYPE_CHECKING

from motorloop.reports import style
from motorloop.reports.content_pid import PIDStep

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["pid_step_figure"]


def pid_step_figure(step: PIDStep) -> Figure:
    """Draw the PID's step (solid) and the PI optimum's (dashed): speed left, actuation right."""
    fig = style.new_figure(6.3, 2.2)
    t = step.time_s
    with style.style_context():
        ax_y, ax_u = fig.subplots(1, 2)
        ax_y.axhline(step.reference_rad_s, label="reference $r$", **style.GUIDE)
        pid = {"color": style.MEASURED["color"], "linestyle": "-"}
        ax_y.plot(t, step.pid_y_rad_s, label="$y$, PID", **pid)
        ax_u.plot(t, step.pid_u_v, label="$u$, PID", **pid)
        if len(step.pi_y_rad_s):
            ax_y.plot(t, step.pi_y_rad_s, label="$y$, PI optimum", **style.SIMULATED)
            ax_u.plot(t, step.pi_u_v, label="$u$, PI optimum", **style.SIMULATED)
        traces = (step.pid_y_rad_s, step.pid_u_v, step.pi_y_rad_s, step.pi_u_v)
        end = style.transient_end_s(t, *traces)
        from matplotlib.ticker import MaxNLocator

        for ax in (ax_y, ax_u):
            ax.set_xlim(float(t[0]), end)
            ax.set_xlabel("time t (s)")
            ax.xaxis.set_major_locator(MaxNLocator(5))  # half-width panels: labels apart
        ax_y.set_ylabel("speed (rad/s)")
        ax_u.set_ylabel("actuation (V)")
        ax_y.set_title("speed, r → y")
        ax_u.set_title("actuation, r → u")
        style.place_legend(ax_y)
        style.place_legend(ax_u)
    return fig
