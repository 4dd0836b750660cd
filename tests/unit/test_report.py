"""``report.html``: self-contained (nothing from the network), the trace embedded compactly,
names escaped, optional inputs tolerated."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import pytest

from netguide.launch.errors import InputError
from netguide.launch.output.report import write_report

EVIL = "</script><script>alert(1)</script>"
DATA_RE = re.compile(r"<script type='application/json' id='run-data'>(.*?)</script>", re.S)


def make_run(
    d: Path,
    robot_ids: tuple[str, str] = ("0", "1"),
    name: str = "tiny",
    directed: bool = False,
) -> Path:
    """3 vertices in a row, 2 robots, 3 frames, a summary and a metrics table."""
    d.mkdir(parents=True, exist_ok=True)
    roadmap = {
        "directed": directed,
        "multigraph": False,
        "graph": {"name": name},
        "nodes": [{"id": v, "x": float(v), "y": 0.0} for v in range(3)],
        "edges": [{"source": 0, "target": 1}, {"source": 1, "target": 2}],
    }
    (d / "roadmap.json").write_text(json.dumps(roadmap))
    a, b = robot_ids
    header = {
        "type": "header",
        "robots": {a: {"start": 0, "goal": 2}, b: {"start": 2, "goal": 0}},
        "sensors": {
            "s0": {"x": 0.5, "y": 0.5, "vertices": [0, 1]},
            "s1": {"x": 2.0, "y": 0.5, "vertices": [2]},
        },
    }
    frames = [{a: 0, b: None}, {a: 1, b: 2}, {a: 2, b: 1}]
    lines = [json.dumps(header)] + [
        json.dumps({"cycle": t, "pos": pos}) for t, pos in enumerate(frames)
    ]
    (d / "trace.jsonl").write_text("\n".join(lines) + "\n")
    summary: dict[str, Any] = {
        "mission": "navigate",
        "robots": 2,
        "cycles": 2,
        "makespan": 2,
        "stuck": False,
        "planning_ms": {"p50": 1.5, "p95": 2.5, "max": 3.0},
        "phase_ms": {"info": {"p50": 0.1, "p95": 0.2}, "maxplus": {"p50": 1.0, "p95": 2.0}},
        "messages": {"info": 4, "maxplus": 12},
        "bytes": {"info": 100, "maxplus": 900},
    }
    (d / "summary.json").write_text(json.dumps(summary))
    (d / "metrics.csv").write_text(
        "cycle,on_roadmap,moved,planning_ms,iterations,enforcements\n0,2,1,1.5,3,0\n1,2,2,3.0,5,1\n"
    )
    return d


def embedded(page: str) -> dict[str, Any]:
    m = DATA_RE.search(page)
    assert m is not None
    data: dict[str, Any] = json.loads(m.group(1))
    return data


def test_self_contained_page_with_the_trace(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    out = write_report(run)
    assert out == run / "report.html"
    page = out.read_text()
    assert page.startswith("<!DOCTYPE html>")
    assert not re.search(r"(src|href)\s*=\s*['\"]?[^'\">]*http", page, re.I)
    assert "http" not in page  # no links, no CDN, not even an SVG namespace URL
    assert not re.search(r"<(link|img|iframe)\b", page, re.I)
    assert not re.search(r"<script[^>]*\bsrc\s*=", page, re.I)
    assert "3 frames" in page
    data = embedded(page)
    assert data["ids"] == ["0", "1"]
    assert data["cycles"] == [0, 1, 2]
    assert data["frames"] == [[0, -1], [1, 2], [2, 1]]  # vertex indices, -1 off the roadmap
    assert data["goal"] == [2, 0]
    assert data["moff"] == 1  # metrics.csv has one row fewer than the trace has frames
    assert page.count("class='plot'") == 4
    assert "Per phase" in page and "maxplus" in page


def test_names_cannot_break_out_of_the_script(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run", robot_ids=(EVIL, "1"), name=EVIL)
    page = write_report(run).read_text()
    # only the page's own two script elements close
    assert page.count("</script>") == 2 == page.count("<script")
    assert "<script>alert" not in page
    assert "&lt;/script&gt;" in page  # the roadmap name, escaped in the title and the heading
    data = embedded(page)
    assert data["ids"][0] == EVIL
    assert data["frames"][0] == [0, -1]


def test_page_is_ascii_whatever_the_names(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run", robot_ids=("r\u00f6bot", "\u2028x"), name="Stra\u00dfe")
    page = write_report(run).read_bytes()
    page.decode("ascii")
    assert embedded(page.decode())["ids"] == ["r\u00f6bot", "\u2028x"]
    assert b"Stra&#223;e" in page


def test_directed_edges_have_arrows(tmp_path: Path) -> None:
    page = write_report(make_run(tmp_path / "run", directed=True)).read_text()
    assert page.count("marker-end='url(#arrow)'") == 2


def test_missing_optional_files(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    for name in ("trace.jsonl", "metrics.csv", "roadmap.json"):
        (run / name).unlink()
    page = write_report(run).read_text()
    assert "no trace.jsonl" in page and "no roadmap.json" in page
    assert "makespan" in page
    assert embedded(page)["frames"] == []

    empty = tmp_path / "empty"
    empty.mkdir()
    page = write_report(empty).read_text()
    assert "no summary.json" in page


def test_trace_without_roadmap_still_embeds_the_frames(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    (run / "roadmap.json").unlink()
    data = embedded(write_report(run).read_text())
    assert len(data["frames"]) == 3
    assert data["frames"][1] == [-1, -1]  # no vertex to place them on


def test_patrol_visits(tmp_path: Path) -> None:
    run = tmp_path / "patrol"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"mission": "stp", "frequency": 0.05}))
    (run / "visits.csv").write_text(
        'time,robot,cell_or_point\n0,0,"1,1"\n2,1,"1,1"\n3,0,"2,1"\n6,0,"1,1"\n'
    )
    page = write_report(run).read_text()
    assert "Visits" in page
    # cell 1,1 is visited at 0, 2 and 6: intervals 2 and 4; the others once
    assert "<th>mean revisit interval</th><td>3</td>" in page
    assert "<th>max revisit interval</th><td>4</td>" in page
    assert "<tr><td>0</td><td>3</td><td>2</td></tr>" in page  # robot 0: 3 visits, 2 cells


def test_malformed_trace_names_the_file(tmp_path: Path) -> None:
    run = make_run(tmp_path / "run")
    with (run / "trace.jsonl").open("a") as fh:
        fh.write("{not json\n")
    with pytest.raises(InputError, match=r"trace\.jsonl:5"):
        write_report(run)


def test_large_run_is_compact(tmp_path: Path) -> None:
    """300 robots and 2000 frames on a 30 x 30 grid: the page stays a few megabytes."""
    run = tmp_path / "big"
    run.mkdir()
    side, robots, frames = 30, 300, 2000
    nodes = [{"id": v, "x": float(v % side), "y": float(v // side)} for v in range(side * side)]
    edges = [{"source": v, "target": v + 1} for v in range(side * side) if v % side != side - 1]
    edges += [{"source": v, "target": v + side} for v in range(side * (side - 1))]
    (run / "roadmap.json").write_text(
        json.dumps({"directed": False, "nodes": nodes, "edges": edges})
    )
    header = {
        "type": "header",
        "robots": {str(r): {"start": r, "goal": 899 - r} for r in range(robots)},
    }
    lines = [json.dumps(header)]
    for t in range(frames):
        pos = {str(r): (r + t) % (side * side) if (r + t) % 7 else None for r in range(robots)}
        lines.append(json.dumps({"cycle": t, "pos": pos}))
    (run / "trace.jsonl").write_text("\n".join(lines) + "\n")
    page = write_report(run).read_text()
    assert f"{frames} frames" in page
    assert len(page) < 4_000_000
    data = embedded(page)
    assert len(data["frames"]) == frames and len(data["frames"][0]) == robots
