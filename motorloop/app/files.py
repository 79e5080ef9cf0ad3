"""The model and design files of a pipeline run, as ``motorloop identify``/``design`` write them.

:func:`model_file_document` is the identified model (the chosen fit) with the
uncertainty set the design covers and the loop's implementation delay;
:func:`design_file_document` is the design with the implementation delay stated. With
them, ``motorloop design --model model.json --safety S`` reproduces the report's
controller and ``motorloop verify --model model.json --design design.json
--uncertainty model.json`` its compliance table.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from motorloop.app.results import PipelineResult

__all__ = ["model_file_document", "design_file_document"]


def model_file_document(
    result: PipelineResult, *, log_paths: Mapping[str, str] | None = None
) -> dict[str, Any]:
    """Return the model file of ``result`` (JSON-ready), see :mod:`motorloop.identify.modelfile`.

    ``log_paths`` maps a log's file name to where it was saved (e.g. ``"step.csv"`` ->
    ``"data/step.csv"``): every absolute path of such a log in the document is replaced
    by its saved path, so the file names the logs as the report's folder holds them
    (and a demo's model file does not change with the name of a temporary folder).

    Raises
    ------
    StageUnavailable
        If the run has no identified model or no design (the delay is the design's).
    """
    from motorloop.identify.modelfile import model_document

    model, done = result.need_model("model file"), result.need_design("model file")
    doc = model_document(
        model.fit,
        uncertainty=model.box.to_dict(),
        implementation_delay=done.inputs.implementation,
    )
    full = done.inputs.full
    if full is not None and full.comparison is not None:
        # As `identify --compare-models` writes it: `design --model` then designs on the
        # recommended second order, as the report did.
        doc["models"] = full.comparison.to_dict()
    return _relocated(doc, log_paths) if log_paths else doc


def _relocated(doc: Any, saved: Mapping[str, str]) -> Any:
    """Return ``doc`` with every absolute path of a saved log replaced by its saved path."""
    if isinstance(doc, dict):
        return {k: _relocated(v, saved) for k, v in doc.items()}
    if isinstance(doc, list):
        return [_relocated(v, saved) for v in doc]
    if isinstance(doc, str) and Path(doc).is_absolute() and Path(doc).name in saved:
        return saved[Path(doc).name]
    return doc


def design_file_document(result: PipelineResult) -> dict[str, Any]:
    """Return the design file of ``result`` (JSON-ready), as ``motorloop design -o`` writes it."""
    from motorloop.optimize.result import PIDesign
    from motorloop.serialize import jsonable

    done = result.need_design("design file")
    impl = done.inputs.implementation
    if isinstance(done.design, PIDesign):
        doc = done.design.to_document(implementation_delay=impl)
    else:  # a frequency-grid design (Ms or disk-margin bounds)
        doc = done.design.to_document(plant=done.inputs.loop_plant)
        doc["implementation_delay"] = impl.to_dict()
    return jsonable(doc)  # type: ignore[no-any-return]
