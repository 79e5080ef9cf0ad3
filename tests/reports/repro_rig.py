"""Run a report folder's ``reproduce.sh --check`` with this interpreter's motorloop."""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path


def run_reproduce(folder: Path) -> tuple[int, dict[str, dict]]:
    """Run ``reproduce.sh --check`` in ``folder``; return (numbers compared, repro JSONs).

    Fails the calling test, with the script's output, unless it exits 0 and reports that
    no number differs.
    """
    env = dict(os.environ, MOTORLOOP=f"{shlex.quote(sys.executable)} -m motorloop")
    done = subprocess.run(
        ["sh", str(folder / "reproduce.sh"), "--check"],
        capture_output=True, text=True, env=env, cwd="/", timeout=1800,
    )  # fmt: skip
    # --check: every number of report.json agrees with the recomputed one.
    assert done.returncode == 0, done.stdout + done.stderr
    found = re.search(r"reproduce check: (\d+) numbers compared, 0 differ", done.stdout)
    assert found, done.stdout
    ran = {p.stem: json.loads(p.read_text()) for p in (folder / "repro").glob("*.json")}
    return int(found.group(1)), ran
