"""The run directory of interfaces.md: ``config.yaml``, ``roadmap.json``, ``trace.jsonl``,
``summary.json``, ``metrics.csv`` (and ``report.html``).

Files are written to a temporary name and renamed, so a crashed run never leaves a truncated
file behind under the real name.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from netguide.nodes.network import SensorNetwork
from netguide.nodes.roadmap import Roadmap


def default_out(mission: str) -> Path:
    stamp = _dt.datetime.now().strftime("%Y%m%d-%H%M%S-%f")
    return Path("runs") / f"{stamp}-{mission}"


def _atomic_write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


class RunDir:
    def __init__(self, path: Path) -> None:
        self.path = path
        path.mkdir(parents=True, exist_ok=True)

    def write_text(self, name: str, text: str) -> Path:
        p = self.path / name
        _atomic_write(p, text)
        return p

    def write_json(self, name: str, obj: Any) -> Path:
        return self.write_text(name, json.dumps(obj, indent=2, sort_keys=False) + "\n")

    def write_roadmap(self, roadmap: Roadmap) -> Path:
        return self.write_json("roadmap.json", roadmap.to_node_link())

    def write_trace(
        self,
        starts: Sequence[int],
        goals: Sequence[int],
        network: SensorNetwork | None,
        frames: Sequence[Mapping[int, int | None]],
    ) -> Path:
        buf = io.StringIO()
        header: dict[str, Any] = {
            "type": "header",
            "robots": {
                str(r): {"start": s, "goal": g}
                for r, (s, g) in enumerate(zip(starts, goals, strict=True))
            },
            "sensors": {},
        }
        if network is not None:
            header["sensors"] = {
                str(n): {
                    "x": float(network.positions[n, 0]),
                    "y": float(network.positions[n, 1]),
                    "vertices": list(network.vertices[n]),
                }
                for n in range(network.m)
            }
        buf.write(json.dumps(header, separators=(",", ":")) + "\n")
        for t, f in enumerate(frames):
            pos = {str(r): f.get(r) for r in range(len(starts))}
            buf.write(json.dumps({"cycle": t, "pos": pos}, separators=(",", ":")) + "\n")
        return self.write_text("trace.jsonl", buf.getvalue())

    def write_csv(self, name: str, rows: Sequence[Mapping[str, Any]]) -> Path:
        buf = io.StringIO()
        if rows:
            w = csv.DictWriter(buf, fieldnames=list(rows[0].keys()))
            w.writeheader()
            for row in rows:
                w.writerow(row)
        return self.write_text(name, buf.getvalue())


def read_trace(path: Path) -> tuple[dict[str, Any], list[dict[int, int | None]]]:
    lines = path.read_text().splitlines()
    header = json.loads(lines[0])
    frames = []
    for line in lines[1:]:
        d = json.loads(line)
        frames.append({int(k): v for k, v in d["pos"].items()})
    return header, frames
