"""The bench thread: stream the plant through its adapter, drive it, and record the scope.

One thread owns the plant link. Every device sample it picks the voltage from the current
*source* (idle at 0 V, an open-loop :class:`~motorloop.plant.experiments.ExperimentPlan`,
or the closed loop with :class:`~motorloop.discrete_pi.DiscretePI`), commands it
through the adapter (which clips it to the plant's validated limit), advances the current
model beside it for y_sim, appends the row to the scope's buffer and to the run's log.

Safety: :meth:`BenchRunner.release` (a driver's tab closed or its websocket lost) returns
to 0 V at the next sample and finishes the run's log as incomplete; :meth:`close`
(server stop, Ctrl-C, SIGTERM) leaves through the adapter's ``close``, which commands
0 V, and finishes the log. A simulated plant on a virtual clock is paced to the wall
clock here, so the scope runs in real time.
"""

from __future__ import annotations

import math
import queue
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motorloop.controller import PIController
from motorloop.discrete_pi import DiscretePID, discretise
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.pid import PIDController
from motorloop.plant.adapter import Measurement, PlantAdapter
from motorloop.plant.clock import VirtualClock
from motorloop.plant.experiments import (
    ExperimentPlan,
    check_plan_limits,
    experiment_columns,
    experiment_metadata,
)
from motorloop.plant.log import LogWriter
from motorloop.studio.requests import LOOP_DELAY_S, REFERENCE_RAD_S, RUN_S, STEP_TIME_S
from motorloop.studio.scope import SampleBuffer, ScopeRow

__all__ = ["BenchRunner", "Completed", "LoopRequest", "resimulate"]

_LOOP_EXTRA = ("tach_v", "sample", "reference_rad_s", "y_sim_rad_s")


@dataclass(frozen=True, slots=True)
class LoopRequest:
    """A closed-loop run on the bench: the design, the reference step and the delay."""

    controller: PIController | PIDController
    """The design to run (a PI or a PID)."""
    reference_rad_s: float
    """Reference after the step, rad/s."""
    delay_s: float = 0.0
    """Delay inserted between the controller and the plant, s (0 or the chosen tau)."""
    step_time_s: float = 0.1
    """When the reference steps, s after the start."""
    duration_s: float = 1.5
    """Length of the run, s."""

    def __post_init__(self) -> None:
        checks = (("reference_rad_s", REFERENCE_RAD_S), ("delay_s", LOOP_DELAY_S),
                  ("step_time_s", STEP_TIME_S), ("duration_s", RUN_S))  # fmt: skip
        for name, bound in checks:
            value = getattr(self, name)
            if not (isinstance(value, int | float) and bound.contains(value)):
                raise ParameterError(f"the loop's {name} must be {bound.text()}; got {value!r}")


@dataclass(frozen=True, slots=True)
class Completed:
    """A run that finished: what ran, its rows, and its log."""

    kind: str
    """``step``, ``sine``, ``sweep`` or ``loop``."""
    request: ExperimentPlan | LoopRequest
    """What ran."""
    rows: tuple[ScopeRow, ...]
    """The samples from its start to its end."""
    log_path: Path
    """The finished log."""
    start_s: float
    """Device time of its first sample, s."""
    complete: bool
    """False when it was cut short (released, stopped)."""


class _ModelTrack:
    """The current model fed with the same input: y_sim (its dead time as a FIFO)."""

    def __init__(self, model: FirstOrderPlant | None, period_s: float) -> None:
        from motorloop.verify.compare import SampledPlant, first_order_plant

        self.model = model
        self.step: SampledPlant | None = None
        if model is not None:
            self.step = first_order_plant(model, period_s)
        delay_s = 0.0 if model is None else model.delay_s
        self.fifo: deque[float] = deque([0.0] * round(delay_s / period_s))
        self.y = 0.0

    def advance(self, voltage_v: float) -> float:
        """Return y_sim at this sample, then apply ``voltage_v`` for one period (nan: no model)."""
        if self.step is None:
            return math.nan
        y = self.y
        self.fifo.append(voltage_v)
        self.y = self.step(self.fifo.popleft())
        return y


def resimulate(model: FirstOrderPlant, rows: list[ScopeRow], period_s: float) -> list[float]:
    """Return y_sim of ``model`` fed with the recorded u of ``rows`` (from the first y).

    What the scope's y_sim would have been had ``model`` been the model all along: after
    Identify, the captured step is compared with the model it gave.

    Examples
    --------
    >>> from motorloop.studio.scope import ScopeRow
    >>> rows = [ScopeRow(k * 1e-3, 2.0, 0.0, 0.0, 2.0, math.nan, 0.0, k) for k in range(3)]
    >>> [round(y, 3) for y in resimulate(FirstOrderPlant(10.0, 100.0), rows, 1e-3)]
    [0.0, 1.903, 3.625]
    """
    track = _ModelTrack(model, period_s)
    if rows:
        track.y = rows[0].y
    return [track.advance(r.u) for r in rows]


class _Delay:
    """A transport delay of whole samples (the loop's delay switch)."""

    def __init__(self, samples: int, initial_v: float = 0.0) -> None:
        self.fifo: deque[float] = deque([initial_v] * samples)

    def __call__(self, value: float) -> float:
        self.fifo.append(value)
        return self.fifo.popleft()


class _Source:
    """Idle: 0 V. Subclasses drive an experiment or a loop."""

    kind = "idle"
    #: When the scope triggers, s after the start (the step; nan: no trigger).
    trigger_after_s = math.nan

    def __init__(self, start_s: float = 0.0) -> None:
        self.start_s = start_s
        self.log: LogWriter | None = None
        self.rows: list[ScopeRow] = []

    def voltage(self, m: Measurement, track: _ModelTrack) -> tuple[float, float, float, float]:
        """Return (u, reference, y_sim, u_sim) for sample ``m``."""
        return 0.0, math.nan, track.advance(0.0), 0.0

    def done(self, m: Measurement) -> bool:
        """Whether the run is over at ``m``."""
        return False

    def columns(self) -> tuple[str, ...]:
        """Return the log's extra columns (after time_s, voltage_v, speed_rad_s)."""
        return _LOOP_EXTRA

    def extra(self, row: ScopeRow) -> list[float | int]:
        """Return the log's extra values for ``row``."""
        return [row.tach_v, row.sample, row.r, row.y_sim]


class _OpenLoop(_Source):
    def __init__(self, plan: ExperimentPlan, start_s: float) -> None:
        super().__init__(start_s)
        self.plan, self.kind = plan, str(plan.kind)
        self.frequency_rad_s = math.nan
        self.trigger_after_s = plan.step_time_s if self.kind == "step" else 0.0

    def voltage(self, m: Measurement, track: _ModelTrack) -> tuple[float, float, float, float]:
        u, self.frequency_rad_s = self.plan.voltage(m.time_s - self.start_s)
        return u, math.nan, track.advance(u), u

    def columns(self) -> tuple[str, ...]:
        # The very columns of `motorloop experiment`, so `identify` reads the log as is.
        return experiment_columns(self.kind)

    def extra(self, row: ScopeRow) -> list[float | int]:
        return [row.tach_v, row.sample, self.frequency_rad_s][: len(self.columns())]

    def done(self, m: Measurement) -> bool:
        return m.time_s - self.start_s >= self.plan.total_s() - 1e-9


class _ClosedLoop(_Source):
    kind = "loop"

    def __init__(
        self, request: LoopRequest, start_s: float, period_s: float, limit_v: float
    ) -> None:
        super().__init__(start_s)
        self.request = request
        self.trigger_after_s = request.step_time_s
        gains = discretise(request.controller, period_s, voltage_limit_v=limit_v)
        # Any kind through the one kernel (the host loop's), its output held to the limit.
        self.real, self.sim = DiscretePID.of(gains), DiscretePID.of(gains)
        n = round(request.delay_s / period_s)
        self.real_delay, self.sim_delay = _Delay(n), _Delay(n)
        self.started = False

    def voltage(self, m: Measurement, track: _ModelTrack) -> tuple[float, float, float, float]:
        q = self.request
        r = q.reference_rad_s if m.time_s - self.start_s >= q.step_time_s else 0.0
        y_sim = track.y
        if not self.started:
            self.real.start(r, m.speed_rad_s, 0.0)
            self.sim.start(r, y_sim, 0.0)
            self.started = True
        u = self.real_delay(self.real.update(r, m.speed_rad_s))
        if track.step is None:  # no model: no simulated loop beside the real one
            return u, r, math.nan, math.nan
        u_sim = self.sim_delay(self.sim.update(r, y_sim))
        return u, r, track.advance(u_sim), u_sim

    def done(self, m: Measurement) -> bool:
        return m.time_s - self.start_s >= self.request.duration_s - 1e-9


class BenchRunner:
    """Own the plant link in a thread; stream, drive and record it (see the module doc)."""

    def __init__(
        self,
        plant: PlantAdapter,
        model: FirstOrderPlant | None,
        *,
        log_dir: str | Path,
        rate_hz: float | None = None,
    ) -> None:
        self.plant = plant
        self.period_s = 1.0 / rate_hz if rate_hz else plant.info.tick_s
        self.log_dir = Path(log_dir)
        self.buffer = SampleBuffer()
        self.completed: queue.SimpleQueue[Completed] = queue.SimpleQueue()
        self.error: BaseException | None = None
        self._model = model
        self._track = _ModelTrack(model, self.period_s)
        self._source: _Source = _Source()
        self._pending: _Source | None = None
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._runs = 0
        self._stops = 0
        self._release_reason = "stopped"
        self._last = Measurement(0.0, 0.0, 0.0, 0.0, 0)
        self.trigger_s = math.nan
        """Device time of the last run's trigger (its step), s; nan before any run."""
        self._thread = threading.Thread(target=self._run, name="motorloop-studio-bench")

    # -- control, from any thread -----------------------------------------------------
    def start(self) -> None:
        """Start streaming."""
        self._thread.start()

    @property
    def busy(self) -> str:
        """The kind of run in progress ("idle" when none)."""
        with self._lock:
            return (self._pending or self._source).kind

    def set_model(self, model: FirstOrderPlant) -> None:
        """Let y_sim follow ``model`` from the next sample on."""
        with self._lock:
            self._model = model

    @property
    def stops(self) -> int:
        """How many times the bench was released (Stop, a driver's tab gone) so far."""
        return self._stops

    def run_experiment(self, plan: ExperimentPlan, *, stops_seen: int | None = None) -> None:
        """Start an open-loop experiment at the next sample (the limit checked first).

        ``stops_seen`` is :attr:`stops` when the request arrived: a request that a Stop
        overtook is refused, never started after the Stop.
        """
        check_plan_limits(plan, self.plant.info.voltage_limit_v)
        if plan.sample_time_s != self.period_s:
            raise ParameterError(
                f"the studio streams at {self.period_s:g} s; plan at that sample time"
            )
        _check_run_length(f"the {plan.kind}", plan.total_s())
        self._queue(_OpenLoop(plan, math.nan), stops_seen)

    def run_loop(self, request: LoopRequest, *, stops_seen: int | None = None) -> None:
        """Start a closed-loop run at the next sample (``stops_seen``: see run_experiment)."""
        limit = self.plant.info.voltage_limit_v
        self._queue(_ClosedLoop(request, math.nan, self.period_s, limit), stops_seen)

    def release(self, reason: str) -> None:
        """Go to 0 V at the next sample; the run in progress ends incomplete.

        Safe from any thread, and never waits on anything but the bench's short lock.
        """
        with self._lock:
            self._pending = _Source()
            self._release_reason = reason
            self._stops += 1

    def close(self, reason: str = "server stopped") -> None:
        """Stop the thread; the adapter leaves the plant at 0 V; the log is finished."""
        self._release_reason = reason
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=10.0)
        self.plant.close()

    @property
    def last(self) -> Measurement:
        """The newest sample."""
        return self._last

    # -- the thread ------------------------------------------------------------------
    def _queue(self, source: _Source, stops_seen: int | None) -> None:
        with self._lock:
            if stops_seen is not None and stops_seen != self._stops:
                raise ParameterError(
                    f"the {source.kind} was not started: Stop was pressed after it was asked for"
                )
            if self.error is not None or self._stop.is_set():
                raise ParameterError(
                    f"the bench has stopped ({self.error or self._release_reason}); "
                    "restart the studio"
                )
            # A pending release (Stop) is not a run: a run asked for after it replaces it.
            busy = self._pending if self._pending is not None else self._source
            if busy.kind != "idle":
                raise ParameterError(
                    f"the {busy.kind} is still running; wait for it to end or press Stop"
                )
            self._pending = source

    def _run(self) -> None:
        plant = self.plant
        try:
            next_sample = self._virtual_stream() if isinstance(plant.clock, VirtualClock) else None
            if next_sample is None:
                plant.start_stream(1.0 / self.period_s)
                next_sample = plant.next_sample
            while not self._stop.is_set():
                self._tick(next_sample())
        except BaseException as err:  # a link fault: record it, the finally makes 0 V
            self.error = err
        finally:
            final = self._zero()
            self._end_source(complete=False, reason=self._release_reason, final_v=final)
            plant.close()

    def _virtual_stream(self) -> Any:
        """Return next_sample() for a simulator on a virtual clock, paced to the wall clock.

        Sample k is read at exactly k periods (a product, not a running sum: summing the
        period 10^4 times drifts enough for the simulator's tick count to repeat one).
        """
        plant, period = self.plant, self.period_s
        k = [round(plant.clock.now() / period)]
        wall0 = time.perf_counter() - plant.clock.now()

        def next_sample() -> Measurement:
            k[0] += 1
            ahead = k[0] * period - (time.perf_counter() - wall0)
            if ahead > 0.004:  # sleep in batches of a few samples, never spin
                time.sleep(ahead)
            plant.clock.sleep_until(k[0] * period)
            return plant.read()

        return next_sample

    def _zero(self) -> float:
        """Command 0 V now and return the voltage the plant reports holding (nan: unknown)."""
        self.plant.stop()
        try:
            return self.plant.read().voltage_v
        except (OSError, ParameterError):
            return math.nan

    def _tick(self, m: Measurement) -> None:
        self._switch(m)
        src = self._source
        if self._track.model is not self._model:
            self._track = _ModelTrack(self._model, self.period_s)
        u, r, y_sim, u_sim = src.voltage(m, self._track)
        commanded = self.plant.send_voltage(u)
        row = ScopeRow(m.time_s, commanded, m.speed_rad_s, y_sim, u_sim, r, m.tach_v, m.sample)
        self.buffer.append(row)
        self._last = m
        if src.log is not None:
            src.rows.append(row)
            src.log.write([m.time_s - src.start_s, commanded, m.speed_rad_s, *src.extra(row)])
            if src.done(m):
                self._end_source(complete=True)

    def _switch(self, m: Measurement) -> None:
        # The pending source stays visible to _queue until it is the source: a request
        # that arrives mid-switch sees the Stop (idle), never the run being ended.
        with self._lock:
            pending = self._pending
        if pending is None:
            return
        if pending.kind == "idle" and self._source.kind != "idle":
            commanded = self.plant.send_voltage(0.0)  # released: 0 V now, not from the next sample
            src = self._source
            if src.log is not None:  # the log ends with the 0 V sample, not the last run's
                row = ScopeRow(m.time_s, commanded, m.speed_rad_s, math.nan, 0.0, math.nan,
                               m.tach_v, m.sample)  # fmt: skip
                src.log.write([m.time_s - src.start_s, commanded, m.speed_rad_s, *src.extra(row)])
            self._end_source(complete=False, reason=self._release_reason, final_v=0.0)
        self._end_source(complete=False, reason=self._release_reason)
        if pending.kind != "idle":
            pending.start_s = m.time_s
            pending.log = self._open_log(pending)
            self.trigger_s = m.time_s + pending.trigger_after_s
        with self._lock:
            self._source = pending
            if self._pending is pending:  # else a newer request replaced it mid-switch
                self._pending = None

    def _open_log(self, src: _Source) -> LogWriter:
        self._runs += 1
        stamp = time.strftime("%Y%m%d-%H%M%S")
        path = self.log_dir / f"studio-{stamp}-{self._runs:03d}-{src.kind}.csv"
        if isinstance(src, _OpenLoop):
            meta = experiment_metadata(src.plan, self.plant)
        else:
            meta = {"kind": "RunLog", "plant_url": self.plant.info.url, **_loop_meta(src)}
        meta["recorded_by"] = "motorloop studio"
        return LogWriter(path, src.columns(), meta)

    def _end_source(self, *, complete: bool, reason: str = "", final_v: float = math.nan) -> None:
        src = self._source
        self._source = _Source()
        if src.log is None:
            return
        error = None if complete else reason
        path = src.log.finish(complete=complete, error=error, final_voltage_v=final_v)
        request = src.plan if isinstance(src, _OpenLoop) else getattr(src, "request", None)
        if request is not None:
            done = Completed(src.kind, request, tuple(src.rows), path, src.start_s, complete)
            self.completed.put(done)


def _check_run_length(what: str, length_s: float) -> None:
    """Refuse a run longer than :data:`~motorloop.studio.requests.RUN_S`, whoever planned it."""
    if not RUN_S.contains(length_s):
        raise ParameterError(
            f"{what} would run {length_s:.4g} s; a bench run lasts at most {RUN_S.high:g} s "
            "(fewer points or a shorter duration)"
        )


def _loop_meta(src: _Source) -> dict[str, Any]:
    q: LoopRequest = src.request  # type: ignore[attr-defined]
    return {
        "controller": q.controller.to_dict(),
        "reference_rad_s": q.reference_rad_s,
        "delay_s": q.delay_s,
        "step_time_s": q.step_time_s,
    }
