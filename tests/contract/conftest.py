"""The CLI contract's harness: run a command in a fresh folder and check the contract.

The contract (``motorloop.cli``): exit 0 ok, 1 a check ran and failed, 2 bad input;
bad input prints exactly one line on stderr, with no traceback and no Python internals,
and leaves no file behind; nothing is written outside the named outputs (no
``.hypothesis/`` in the user's folder); no warnings text from libraries.

Commands run in-process through :func:`motorloop.cli.main` (fast enough for a table of
cases and Hypothesis), each in a fresh copy of a folder of fixtures: good and bad
inputs, a regular file ``afile`` and a folder ``adir`` to aim outputs at.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

from motorloop.cli import main

#: Words that only Python internals would put in a message.
INTERNALS = re.compile(
    r"Traceback|__\w+__|\b[A-Z]\w*(Error|Exception|Warning)\b|\bWARNING\b|"
    r"positional argument|object has no attribute|unexpected keyword|site-packages"
)

MOTOR = "R = 2.0\nL = 0.002\nKe = 0.05\nKn = 0.05\nJ = 3.375e-5\nb = 1e-4\n"


@dataclass(frozen=True)
class Outcome:
    """What one command did: exit code, stdout, stderr and the files it left behind."""

    argv: tuple[str, ...]
    code: int
    out: str
    err: str
    new_files: tuple[str, ...]

    @property
    def err_lines(self) -> list[str]:
        return [line for line in self.err.splitlines() if line.strip()]


def _tree(root: Path) -> set[str]:
    return {str(p.relative_to(root)) for p in root.rglob("*")}


@contextlib.contextmanager
def _inside(folder: Path):
    old = Path.cwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(old)


def run_in(fixtures: Path, work: Path, argv: list[str] | str) -> Outcome:
    """Run ``motorloop ARGV`` in a fresh copy of ``fixtures`` at ``work``."""
    args = shlex.split(argv) if isinstance(argv, str) else list(argv)
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(fixtures, work, symlinks=True)
    before = _tree(work)
    out, err = io.StringIO(), io.StringIO()
    with (
        _native_stderr() as native,
        _inside(work),
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
    ):
        try:
            code = main(args)
        except SystemExit as stop:  # argparse exits on usage errors
            code = stop.code if isinstance(stop.code, int) else 2
    new = tuple(sorted(_tree(work) - before))
    return Outcome(tuple(args), int(code), out.getvalue(), err.getvalue() + native(), new)


@contextlib.contextmanager
def _native_stderr():
    """Capture what C libraries (CasADi, IPOPT) write to file descriptor 2 meanwhile."""
    import tempfile

    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile(mode="w+b") as sink:
        os.dup2(sink.fileno(), 2)
        text: list[str] = []
        try:
            yield lambda: "".join(text)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            sink.seek(0)
            text.append(sink.read().decode("utf-8", "replace"))


def run_process(fixtures: Path, work: Path, argv: list[str]) -> Outcome:
    """Run ``python -m motorloop ARGV`` in a fresh copy of ``fixtures`` at ``work``.

    For commands that cannot run in-process under a test (``verify`` runs Hypothesis
    itself, which refuses to nest inside a Hypothesis test).
    """
    if work.exists():
        shutil.rmtree(work)
    shutil.copytree(fixtures, work, symlinks=True)
    before = _tree(work)
    done = subprocess.run(
        [sys.executable, "-m", "motorloop", *argv],
        cwd=work,
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
    )
    new = tuple(sorted(_tree(work) - before))
    return Outcome(tuple(argv), done.returncode, done.stdout, done.stderr, new)


def assert_contract(outcome: Outcome, *, allowed_files: tuple[str, ...] = ()) -> None:
    """Check the contract whatever the exit code."""
    where = f"motorloop {' '.join(outcome.argv)}"
    assert outcome.code in (0, 1, 2), f"{where}: exit {outcome.code}: {outcome.err}"
    assert ".hypothesis" not in {Path(f).parts[0] for f in outcome.new_files}, where
    assert "Warning" not in outcome.err and "WARNING" not in outcome.err, where
    if outcome.code == 2:
        lines = outcome.err_lines
        assert len(lines) == 1, f"{where}: stderr has {len(lines)} lines: {outcome.err!r}"
        assert not INTERNALS.search(lines[0]), f"{where}: Python internals in {lines[0]!r}"
        assert outcome.new_files == (), f"{where}: left {outcome.new_files}"
    else:
        stray = [f for f in outcome.new_files if not f.startswith(allowed_files or ("\0",))]
        assert not stray, f"{where}: wrote {stray} outside its named outputs"


def _build_fixtures(folder: Path) -> None:
    (folder / "afile").write_text("a regular file\n")
    (folder / "adir").mkdir()
    for argv in (
        "experiment step -o step.csv",
        "identify step step.csv -o model.json",
        "design --k0 2 --a 40 -o d.json",
    ):
        result = run_in(folder, folder.parent / "build", argv)
        assert result.code == 0, result.err
        for name in result.new_files:
            shutil.copy(folder.parent / "build" / name, folder / name)
    files = {
        "banana.json": json.dumps({"kind": "Banana", "k0": 2.0, "a": 40.0}),
        "unc.json": json.dumps({"k0": [1.5, 2.5], "a": [30.0, 50.0]}),
        "unc_bad.json": json.dumps({"k0": [1.5, 2.5], "a": [30.0, 50.0], "foo": 1}),
        "motor.toml": MOTOR,
        "motor_extra.toml": MOTOR + "foo = 1\n",
        "motor_missing.toml": "R = 1.0\nL = 0.5\nKe = 0.01\n",
        "p_ok.toml": "[motor]\n" + MOTOR,
        "p_delays.toml": "[motor]\n" + MOTOR + "[experiments]\ndelays_s = []\n",
        "p_factors.toml": "[motor]\n" + MOTOR + "[experiments]\nsweep_k1_factors = [0]\n",
        "p_ftp.toml": '[plant]\nurl = "ftp://nowhere"\n[motor]\n' + MOTOR,
        "empty.csv": "",
        "text.json": "not json at all",
        "plants_nan.csv": "k0,a\n16,40\nnan,40\n",
    }
    for name, text in files.items():
        (folder / name).write_text(text)
    (folder / "binary.csv").write_bytes(bytes(range(256)) * 4)


@pytest.fixture(scope="session")
def fixtures(tmp_path_factory) -> Path:
    """A folder of good and hostile inputs, built once per session."""
    folder = tmp_path_factory.mktemp("contract") / "fixtures"
    folder.mkdir()
    _build_fixtures(folder)
    return folder


@pytest.fixture
def cli(fixtures, tmp_path):
    """Return ``run(argv) -> Outcome``: each call in a fresh copy of the fixtures."""
    counter = iter(range(1_000_000))

    def run(argv: list[str] | str) -> Outcome:
        return run_in(fixtures, tmp_path / f"work{next(counter)}", argv)

    return run


@pytest.fixture
def cli_process(fixtures, tmp_path):
    """Return ``run(argv) -> Outcome`` running each call in a subprocess."""
    counter = iter(range(1_000_000))

    def run(argv: list[str]) -> Outcome:
        return run_process(fixtures, tmp_path / f"proc{next(counter)}", argv)

    return run
