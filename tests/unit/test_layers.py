"""The import-linter contracts of pyproject.toml hold, and they catch a layer pointing up.

The check runs on a throw-away tree that mirrors the installed names (``netguide/<folder>``):
links to the source folders, and for the broken case a copy of ``nodes/`` with one module that
imports ``launch``. The source tree itself is never written to.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("importlinter")

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = ("runtime", "nodes", "robots", "patrol", "launch")
LINT = Path(sys.executable).with_name("lint-imports")


def _tree(tmp_path: Path, copied: tuple[str, ...] = ()) -> Path:
    pkg = tmp_path / "tree" / "netguide"
    pkg.mkdir(parents=True)
    for d in FOLDERS:
        if d in copied:
            shutil.copytree(ROOT / d, pkg / d, ignore=shutil.ignore_patterns("__pycache__"))
        else:
            (pkg / d).symlink_to(ROOT / d, target_is_directory=True)
    return pkg.parent


def _lint(tree: Path, *contracts: str) -> subprocess.CompletedProcess[str]:
    args = [str(LINT), "--no-cache", "--no-logo", str(ROOT / "pyproject.toml")]
    for c in contracts:
        args += ["--contract", c]
    env = {**os.environ, "PYTHONPATH": str(tree)}
    return subprocess.run(args, cwd=tree, env=env, capture_output=True, text=True, timeout=120)


@pytest.mark.skipif(not LINT.exists(), reason="lint-imports is not installed")
def test_the_layers_point_down(tmp_path: Path) -> None:
    done = _lint(_tree(tmp_path), "layers", "patrols", "patrol-robots", "wire")
    assert done.returncode == 0, done.stdout + done.stderr


@pytest.mark.skipif(not LINT.exists(), reason="lint-imports is not installed")
def test_a_launch_import_in_nodes_breaks_the_layers(tmp_path: Path) -> None:
    tree = _tree(tmp_path, copied=("nodes",))
    (tree / "netguide" / "nodes" / "upward.py").write_text(
        "from netguide.launch.errors import InputError\n"
    )
    done = _lint(tree, "layers")
    assert done.returncode != 0
    assert "netguide.nodes is not allowed to import netguide.launch" in done.stdout
    assert "netguide.nodes.upward -> netguide.launch.errors" in done.stdout
