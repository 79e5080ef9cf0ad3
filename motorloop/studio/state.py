"""The studio's shared state and the answer to every websocket request.

The state (the current model, the design, Table 1, the last step, the delay gate) is
shared by all tabs. Each handler takes a request, calls motorloop's engines, and returns
the messages to send: to the asking tab (``"me"``), to every bench tab (``"bench"``) or to
every tab (``"all"``). Handlers run in a worker thread; they never touch the sockets.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from motorloop.controller import PIController
from motorloop.errors import ParameterError
from motorloop.model import FirstOrderPlant
from motorloop.pid import PIDController
from motorloop.specs import Specs
from motorloop.studio.capture import DelayGate, StepCapture, TableRow, table_bode
from motorloop.studio.requests import Request, check_design
from motorloop.studio.runner import BenchRunner, Completed, resimulate
from motorloop.studio.scope import REPLAY_SAMPLES

__all__ = ["StudioState", "Outgoing", "BENCH_REQUESTS"]

#: What the designer says while the studio has no model (it starts with none: issue 25).
NO_MODEL = (
    "no model yet: run a step on the bench and press Identify (or capture Table 1 and "
    "identify from it), or enter k0 and a in the designer"
)
#: What it says while there is no design (it starts with none: the student sets one).
NO_DESIGN = "no design yet: set k1 and z (the sliders or the numbers), or press Optimise"

#: (audience, message): audience is "me", "bench" or "all".
Outgoing = list[tuple[str, dict[str, Any]]]

#: The designer's simulated reference step, rad/s (the bench's default step).
DESIGNER_REFERENCE_RAD_S = 50.0
#: Requests that drive the plant: only the bench's driving tab may send them (Stop is not
#: one: any tab may stop the plant, and Stop never waits behind another request).
BENCH_REQUESTS = frozenset(
    {"experiment", "loop", "model_run", "identify", "clear_table", "delete_row"}
)


def specs_from(request: Mapping[str, Any], current: Specs) -> Specs:
    """Return the specs of a checked request (missing fields keep their current values)."""
    given = request.get("specs")
    if not isinstance(given, Mapping):
        return current
    return Specs(**{**current.to_dict(), **given})


@dataclass
class StudioState:
    """Everything the tabs share (mutable, guarded by ``lock``)."""

    runner: BenchRunner
    """The bench thread."""
    model: FirstOrderPlant | None
    """The current model: y_sim follows it and the designer designs for it (None: none yet)."""
    controller: PIController | None
    """The design the designer shows and the bench runs (None: none yet)."""
    derivative: tuple[float, float] | None = None
    """The PID's (kd, tf) when the designer's PID is selected (None: the PI)."""
    specs: Specs = field(default_factory=Specs)
    """The designer's specs."""
    table: list[TableRow] = field(default_factory=list)
    """Table 1, filled in as sines are captured."""
    step: StepCapture | None = None
    """The last captured step."""
    gate: DelayGate = field(default_factory=DelayGate)
    """Model runs with a delay, for the delay switch."""
    model_source: str = "none yet"
    """Where the model came from (step, Table 1, design file), for its file."""
    model_ci95: dict[str, Any] | None = None
    """The fit's ci95 intervals of k0 and a when the model is a step fit (its box)."""
    optimum: tuple[FirstOrderPlant, PIController | PIDController, Specs, dict[str, Any]] | None = (
        None
    )
    """The last Optimise's plant, controller, specs and design document."""
    stopping: str = ""
    """Why the server is stopping (a signal), once it is: every run's log says so."""
    curve_due: bool = False
    """A settled view was answered without its root locus' curve: :meth:`locus_curve` owes it."""
    lock: threading.Lock = field(default_factory=threading.Lock)
    """Guards the fields above."""

    # -- what a tab sees on arrival -----------------------------------------------------
    def hello(self, role: str, page: str) -> dict[str, Any]:
        """Return the first message to a tab: its role and the shared state."""
        info = self.runner.plant.info
        read_only = (
            "read-only: another tab drives this plant; close it to take over"
            if role == "observer"
            else ""
        )
        return {
            "type": "hello",
            "role": role,
            "page": page,
            "read_only_reason": read_only,
            "plant": {
                "url": info.url,
                "name": info.name,
                "voltage_limit_v": info.voltage_limit_v,
                "tick_s": info.tick_s,
            },
            **self._model_message(),
            **self._design_message(),
            "table": [r.to_message() for r in self.table],
            "table_bode": table_bode(tuple(self.table)),
        }

    def _table_message(self) -> dict[str, Any]:
        """Return Table 1 for every tab: its rows and their Bode plot (guide 3.5)."""
        rows = tuple(self.table)
        return {"type": "table", "rows": [r.to_message() for r in rows], "bode": table_bode(rows)}

    def _model_message(self) -> dict[str, Any]:
        return {"model": None if self.model is None else self.model.to_dict()}

    def _design_message(self) -> dict[str, Any]:
        kd, tf = self.derivative or (0.0, 0.0)
        gains = {"k1": None, "z": None} if self.controller is None else self.controller.to_dict()
        return {
            "design": {
                **gains,
                "kind": "pi" if self.derivative is None else "pid",
                "kd": kd,
                "tf": tf,
                "specs": self.specs.to_dict(),
            }
        }

    # -- dispatch ----------------------------------------------------------------------
    def handle(self, request: Request) -> Outgoing:
        """Answer one checked request (:func:`~motorloop.studio.requests.check_request`).

        Raises MotorloopError when the engines refuse it.
        """
        if request.type == "optimise":  # seconds long: it takes the lock only to read and write
            return self.optimise(request)
        handler: Callable[[Request], Outgoing] = getattr(self, f"_on_{request.type}")
        with self.lock:
            return handler(request)

    # -- the designer ------------------------------------------------------------------
    def need_model(self) -> FirstOrderPlant:
        """Return the model, or raise saying how to get one (the studio starts without)."""
        if self.model is None:
            raise ParameterError(NO_MODEL)
        return self.model

    def need_design(self) -> PIController | PIDController:
        """Return the design the bench runs, or raise saying how to set one."""
        if self.controller is None:
            raise ParameterError(NO_DESIGN)
        return _with_derivative(self.controller, self.derivative)

    def _on_view(self, request: Request) -> Outgoing:
        model = self.need_model()
        current = self.controller
        k1 = request.get("k1", None if current is None else current.k1)
        z = request.get("z", None if current is None else current.z)
        if k1 is None or z is None:
            raise ParameterError(NO_DESIGN)
        controller, specs = PIController(k1=k1, z=z), specs_from(request, self.specs)
        derivative = (request["kd"], request["tf"]) if request.get("kind") == "pid" else None
        shown = _with_derivative(controller, derivative)
        live = request["input"] == "live"
        view = self._view(model, shown, specs, request.get("id"), live=live)
        # only once it could be shown
        self.controller, self.derivative, self.specs = controller, derivative, specs
        return [view]

    @property
    def design(self) -> PIController | PIDController | None:
        """The design the bench runs: the PI, or the PID when it is selected (None: none yet)."""
        return None if self.controller is None else self.need_design()

    def _view(
        self,
        model: FirstOrderPlant,
        controller: PIController | PIDController,
        specs: Specs,
        request_id: Any,
        *,
        live: bool = False,
    ) -> tuple[str, dict[str, Any]]:
        """Return the designer's view of a design; raise, changing nothing, if it fails.

        The view's loop is the one Optimise designs and ``motorloop verify`` checks: the
        model with the shared question's implementation delay (the PI runs sampled).
        The root locus' curve is not in it: a settled design's follows as its own message
        (:meth:`locus_curve`), a knob still moving (``live``) keeps the curve it had.
        """
        from motorloop.defaults import DEFAULT_QUESTION
        from motorloop.studio.designview import PageMessage, design_view

        view = design_view(
            DEFAULT_QUESTION.implementation.in_loop(model),
            controller,
            specs,
            reference_rad_s=DESIGNER_REFERENCE_RAD_S,
            voltage_limit_v=self.runner.plant.info.voltage_limit_v,
            locus_curve=False,
        )
        self.curve_due = not live
        impl = DEFAULT_QUESTION.implementation.describe()
        message = {"type": "view", "id": request_id, **view.to_message(), "implementation": impl}
        return ("me", PageMessage(message))

    def locus_curve(self) -> Outgoing:
        """Return the root locus' curve of the design shown, once after a settled view.

        The view is answered first (its figures and the design's roots); the curve,
        the costliest figure, follows in a message of its own naming the design it is of,
        and nothing when no settled view is waiting for one.
        """
        from motorloop.defaults import DEFAULT_QUESTION
        from motorloop.studio.designview import controller_message, locus_message, view_locus

        with self.lock:
            if not self.curve_due or self.model is None or self.controller is None:
                return []
            self.curve_due = False
            model, design = self.model, self.need_design()
        locus = view_locus(DEFAULT_QUESTION.implementation.in_loop(model), design)
        message = {
            "type": "locus",
            "controller": controller_message(design),
            "locus": locus_message(locus),
        }
        return [("me", message)]

    def optimise(self, request: Request) -> Outgoing:
        """Answer an Optimise: the synthesis of the kind selected, run without the lock.

        It takes seconds (a PID's above all), so the state is read under the lock, the
        synthesis runs without it (the tab's views are answered meanwhile), and its
        optimum is taken under the lock again, unless the model changed in between.
        """
        from motorloop.studio.designs import optimise

        with self.lock:
            model, specs = self.need_model(), specs_from(request, self.specs)
        kind = request["kind"]
        outcome = optimise(model, specs, objective=request["objective"], kind=kind)
        answer = {"type": "optimised", "kind": kind, **outcome.to_message()}
        out: Outgoing = [("me", answer)]
        with self.lock:
            if model != self.model:
                answer["feasible"] = False
                answer["message"] = "the model changed while Optimise ran; press Optimise again"
                return out
            self.specs = specs
            if outcome.controller is None:
                return out
            pi, derivative = _split(outcome.controller)
            shown = _with_derivative(pi, derivative)  # on the page's knobs, as a view
            out.append(self._view(model, shown, specs, request.get("id")))
            self.controller, self.derivative = pi, derivative
            self.optimum = (model, shown, specs, outcome.document)
        return out

    def _on_load(self, request: Request) -> Outgoing:
        from motorloop.studio.designs import read_design_document

        document = request.get("document")
        if document is None:
            raise ParameterError("load needs the design file's JSON object as 'document'")
        plant, controller, specs = read_design_document(document)
        check_design(controller)
        specs = specs or self.specs
        pi, derivative = _split(controller)
        shown = _with_derivative(pi, derivative)  # on the page's knobs, as a view shows it
        model = plant or self.need_model()
        view = self._view(model, shown, specs, request.get("id"))
        self.controller, self.derivative, self.specs = pi, derivative, specs  # shown
        out: Outgoing = []
        if plant is not None and plant != self.model:
            out += self._set_model(plant, "design file")
        return [*out, view]

    def _on_to_bench(self, request: Request) -> Outgoing:
        self.need_design()
        return [("all", {"type": "design", **self._design_message()})]

    def _on_set_model(self, request: Request) -> Outgoing:
        model = FirstOrderPlant(request["k0"], request["a"], request["delay_s"])
        return self._set_model(model, "entered in the designer")

    def design_document(self) -> dict[str, Any]:
        """Return the current design as a design file (``motorloop design -o`` format).

        The controller is the one shown: the PI (a ``PIDesign``), or the PID when it is
        selected (a ``PIDDesign``, as ``motorloop design --controller pid -o`` writes).
        Right after Optimise (same model, design and specs) it is the optimum's own
        document, its objective and binding specs; a hand-tuned design says ``manual``.
        The plant is the loop's, its implementation delay stated, as Optimise's.
        """
        from motorloop.defaults import DEFAULT_QUESTION
        from motorloop.serialize import jsonable
        from motorloop.studio.designs import design_document

        impl = DEFAULT_QUESTION.implementation
        with self.lock:
            model, design = self.need_model(), self.need_design()
            if self.optimum is not None and self.optimum[:3] == (model, design, self.specs):
                return dict(jsonable(self.optimum[3]))
            return design_document(model, design, self.specs, implementation=impl)

    def model_document(self) -> dict[str, Any]:
        """Return the current model as a model file (what ``motorloop verify --model`` reads)."""
        from motorloop.serialize import jsonable

        with self.lock:
            document: dict[str, Any] = {
                "kind": "IdentifiedModel",
                "plant": self.need_model().to_dict(),
                "source": f"motorloop studio: {self.model_source}",
            }
            if self.model_ci95 is not None:
                document["ci95"] = {k: list(self.model_ci95[k]) for k in ("k0", "a")}
            return dict(jsonable(document))

    # -- the bench ---------------------------------------------------------------------
    def _on_experiment(self, request: Request) -> Outgoing:
        from motorloop.plant.experiments import ExperimentPlan, plan_sweep

        kind = request["kind"]
        common = {
            "kind": kind,
            "sample_time_s": self.runner.period_s,
            **{k: request[k] for k in ("amplitude_v", "offset_v", "step_time_s")},
        }
        if kind == "sweep":
            if self.model is None:  # the guide's 3.4: the band is [a/10, 5a], a from 3.3
                raise ParameterError(
                    "a sweep is planned around the model's pole a: run a step and press "
                    "Identify first (guide 3.3), or run single sines"
                )
            freqs, cycles, planner = plan_sweep(self.model.a, request["points"])
            plan = ExperimentPlan(
                **common, frequencies_rad_s=freqs, segment_cycles=cycles, planner=planner
            )
        else:
            plan = ExperimentPlan(
                **common,
                duration_s=request["duration_s"],
                frequency_rad_s=request["frequency_rad_s"],
            )
        self.runner.run_experiment(plan, stops_seen=request.stops_seen)
        return [("bench", {"type": "started", "kind": kind, "duration_s": plan.total_s()})]

    def _on_loop(self, request: Request) -> Outgoing:
        from motorloop.studio.runner import LoopRequest

        delay, design = request["delay_s"], self.need_design()
        if self.model is not None or delay > 0.0:  # a delay is let in after a model run only
            self.gate.check(self.need_model(), design, delay)
        loop = LoopRequest(
            design, request["reference_rad_s"], delay, duration_s=request["duration_s"]
        )
        self.runner.run_loop(loop, stops_seen=request.stops_seen)
        return [("bench", {"type": "started", "kind": "loop", "duration_s": loop.duration_s})]

    def _on_model_run(self, request: Request) -> Outgoing:
        from motorloop.studio.capture import run_on_model

        run = run_on_model(
            self.need_model(),
            self.need_design(),
            request["delay_s"],
            reference_rad_s=request["reference_rad_s"],
            voltage_limit_v=self.runner.plant.info.voltage_limit_v,
        )
        self.gate.record(run)
        return [("bench", {"type": "model_run", **run.to_message()})]

    def _on_identify(self, request: Request) -> Outgoing:
        from motorloop.studio.capture import identify_table

        if request["source"] == "table":
            if len(self.table) < 2:
                raise ParameterError("Table 1 has fewer than 2 rows; capture more sines first")
            return self._set_model(identify_table(tuple(self.table)).plant, "Table 1")
        if self.step is None:
            raise ParameterError("no step captured yet; run a step first")
        ci95 = self.step.fit.ci95
        box = {k: ci95[k] for k in ("k0", "a")} if {"k0", "a"} <= set(ci95) else None
        return self._set_model(self.step.fit.plant, "step", ci95=box)

    def _on_clear_table(self, request: Request) -> Outgoing:
        self.table.clear()
        return [("all", self._table_message())]

    def _on_delete_row(self, request: Request) -> Outgoing:
        row = request["row"]
        if row > len(self.table):
            raise ParameterError(f"Table 1 has {len(self.table)} rows; there is no row {row}")
        del self.table[row - 1]
        return [("all", self._table_message())]

    def _set_model(
        self, model: FirstOrderPlant, source: str, *, ci95: dict[str, Any] | None = None
    ) -> Outgoing:
        from motorloop.studio.designview import series

        self.model, self.model_source, self.model_ci95 = model, source, ci95
        self.runner.set_model(model)
        buffer = self.runner.buffer
        newest, rows = buffer.since(buffer.seq - REPLAY_SAMPLES)
        y_sim = resimulate(model, rows, self.runner.period_s)
        buffer.redraw_y_sim(newest - len(rows), y_sim)  # a tab opened later replays it
        redrawn = {"type": "y_sim", "t": series([r.t for r in rows]), "y_sim": series(y_sim)}
        return [
            ("all", {"type": "model", "source": source, **self._model_message()}),
            ("bench", redrawn),
        ]

    # -- finished runs -----------------------------------------------------------------
    def completed(self, done: Completed) -> Outgoing:
        """Analyse a finished run: the step's 63 % readout, or Table 1 rows."""
        from motorloop.studio.capture import capture_sines, capture_step

        out: Outgoing = [
            ("bench", {"type": "done", "kind": done.kind, "log": str(done.log_path),
                       "complete": done.complete})
        ]  # fmt: skip
        if not done.complete or done.kind == "loop":
            return out
        if done.kind == "step":
            capture = capture_step(done.log_path, done.start_s)
            with self.lock:
                self.step = capture
            return out + [("bench", {"type": "step_capture", **capture.to_message()})]
        rows = capture_sines(done.log_path, offset_v=getattr(done.request, "offset_v", math.nan))
        with self.lock:
            self.table.extend(rows)
            table = self._table_message()
        return out + [("all", table)]


def _split(
    controller: PIController | PIDController,
) -> tuple[PIController, tuple[float, float] | None]:
    """Return a design on the page's knobs: the PI part (k1 = ki, z = ki/kp) and (kd, tf)."""
    if isinstance(controller, PIController):
        return controller, None
    pi = PIController(k1=controller.ki, z=controller.ki / controller.kp)
    return pi, (controller.kd, controller.tf)


def _with_derivative(
    pi: PIController, derivative: tuple[float, float] | None
) -> PIController | PIDController:
    """Return ``pi``, or the PID with its kp and ki and the derivative (kd, tf)."""
    if derivative is None:
        return pi
    kd, tf = derivative
    return PIDController(kp=pi.kp, ki=pi.ki, kd=kd, tf=tf)
