"""Reports built once per session and shared by the reproduce, design.m and consistency tests."""

from pathlib import Path

import pytest

from motorloop.cli import main

#: The fixture project of real-looking logs (see data/PROVENANCE.md).
FIXTURE = Path(__file__).parent / "data" / "fixture.toml"
#: The demo's motor with ``[design] controller = "pid"`` (issue 23).
PID_PROJECT = Path(__file__).parent / "data" / "pid.toml"


@pytest.fixture(scope="session")
def built_report(tmp_path_factory):
    """Return ``build(kind)``: the output folder of the "demo", "fixture" or "pid" report."""
    folders: dict[str, Path] = {}

    def build(kind: str) -> Path:
        if kind not in folders:
            out = tmp_path_factory.mktemp(kind) / "out"
            if kind == "demo":
                code = main(["demo", "--out", str(out), "--json"])
            elif kind == "pid":
                code = main(["report", str(PID_PROJECT), "--out", str(out), "--json"])
            else:
                code = main(["report", str(FIXTURE), "--out", str(out), "--json"])
            assert code == 0
            folders[kind] = out
        return folders[kind]

    return build
