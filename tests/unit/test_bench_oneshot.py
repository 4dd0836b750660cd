"""``netguide bench navigate --suite oneshot`` on tiny instances written here: the row says
solved / not solved as the definition does (bench.md "The one-shot suite")."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from netguide.launch.bench.navigate import Options
from netguide.launch.bench.oneshot import oneshot, oneshot_jobs, parse_settings
from netguide.launch.cli.main import main
from netguide.launch.errors import InputError


def _data(tmp: Path, instances: list[list[tuple[int, int]]], n: int = 6) -> Path:
    """A data folder whose ``dense8`` is a path of ``n`` vertices with these instances."""
    pa = tmp / "data" / "paper-analog"
    (pa / "dense8").mkdir(parents=True)
    graph = {
        "directed": False,
        "multigraph": False,
        "graph": {},
        "nodes": [{"id": v, "x": float(v), "y": 0.0} for v in range(n)],
        "links": [{"source": v, "target": v + 1} for v in range(n - 1)],
    }
    (pa / "dense8.roadmap.json").write_text(json.dumps(graph))
    for k, pairs in enumerate(instances):
        agents = [{"start": s, "goal": g} for s, g in pairs]
        (pa / "dense8" / f"agents-{k:02d}.json").write_text(json.dumps({"agents": agents}))
    (tmp / "data" / "ANCHORS.md").write_text("anchors\n")
    return tmp / "data"


def test_rows_say_solved_and_not_solved(tmp_path):
    # instance 0: both robots reach their goals; instance 1: two robots must pass each other on
    # a path, which no plan can do (robots on a path keep their order): at most one is ever
    # home, and the run goes on to the 200-cycle cap
    data = _data(tmp_path, [[(0, 2), (5, 4)], [(0, 1), (1, 0)]])
    opt = Options(jobs=1, data=data, instances=(0, 1), settings=("dense8",), sensors=(2,))
    rows = oneshot(tmp_path / "out", opt, progress=False)
    ok, swap = sorted(rows, key=lambda r: r["instance"])
    assert ok["solved"] is True and ok["home"] == 2 and ok["collisions"] == 0
    assert ok["lb"] == 3 and ok["soc"] >= 3 and ok["soc_over_lb"] == pytest.approx(ok["soc"] / 3)
    assert ok["makespan"] == ok["cycles"] >= 2
    assert swap["solved"] is False and swap["home_max"] <= 1 and swap["cycles"] == 200
    assert swap["soc_over_lb"] is None and swap["makespan"] is None
    md = (tmp_path / "out" / "bench.md").read_text()
    assert "| dense8 | 2 | 1/2 |" in md and "PIBT" in md and "23/25" in md
    csv_lines = (tmp_path / "out" / "bench.csv").read_text().splitlines()
    assert len(csv_lines) == 3 and csv_lines[0].startswith("setting,instance,robots,solved")


def test_settings_and_instances_are_checked(tmp_path, capsys):
    assert parse_settings([]) == ("dense8", "dense4", "sparse4", "roadmap2c", "roadmap")
    assert parse_settings(["dense8,sparse4", "dense8"]) == ("dense8", "sparse4")
    assert "random-32-32-10" in parse_settings(["all"])
    with pytest.raises(InputError, match="unknown setting"):
        parse_settings(["dense9"])
    data = _data(tmp_path, [[(0, 2)]])
    with pytest.raises(InputError, match="no instance 3"):
        oneshot_jobs(Options(data=data, instances=(0, 3), settings=("dense8",)))
    assert main(["bench", "navigate", "--suite", "oneshot", "--settings", "dense9"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--settings dense9: unknown setting" in err[0]
    args = ["bench", "navigate", "--suite", "oneshot", "--instances", "4-2"]
    assert main(args) == 2
    assert "--instances 4-2" in capsys.readouterr().err
