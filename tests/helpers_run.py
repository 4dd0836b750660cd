"""``netguide run`` of a config as a user runs it: in a process of its own, from the command
line, with its run directory and the promise that nothing of the deployment is left."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml
from conftest import children_of


def run_cli(
    tmp_path: Path, data: dict[str, Any], *, timeout: float = 200
) -> tuple[subprocess.CompletedProcess[str], dict[str, Any], Path]:
    """Write ``data`` as a config, ``netguide run`` it into ``tmp_path / "run"`` and return
    the finished process, its ``summary.json`` and the run directory; fails if a process of
    the deployment is left behind."""
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump(data))
    out = tmp_path / "run"
    before = children_of(os.getpid())
    p = subprocess.run(
        [sys.executable, "-m", "netguide.launch.cli.main", "run", str(config), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert children_of(os.getpid()) <= before  # nothing of the deployment is left
    summary = json.loads((out / "summary.json").read_text())
    return p, summary, out
