"""``netguide simulate`` with ``mission: area-patrol`` and ``mission: fence-patrol``: exit codes,
the run directory (interfaces.md), reproducibility, and the config sections' errors."""

from __future__ import annotations

import csv
import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest
import yaml

from netguide.launch.cli.main import main
from netguide.launch.config.model import load_config
from netguide.launch.missions.fence.simulate import fence_config, run_trajectory
from netguide.patrol.fence import experiment as fexp
from netguide.patrol.fence.simulate import cycle_intervals

DEFAULTS = resources.files("netguide.launch").joinpath("defaults")
AREA = str(DEFAULTS.joinpath("area-patrol.yaml"))
FENCE = str(DEFAULTS.joinpath("fence-patrol.yaml"))
VISITS_HEADER = ["time", "robot", "cell_or_point"]


def simulate(cfg: str, out: Path, *extra: str) -> dict:
    assert main(["simulate", cfg, "--out", str(out), *extra]) == 0
    return json.loads((out / "summary.json").read_text())


def visits(out: Path) -> list[dict[str, str]]:
    with (out / "visits.csv").open(newline="") as fh:
        reader = csv.DictReader(fh)
        assert reader.fieldnames == VISITS_HEADER
        return list(reader)


def same_figures(a: dict, b: dict) -> bool:
    return {k: v for k, v in a.items() if k != "wall_s"} == {
        k: v for k, v in b.items() if k != "wall_s"
    }


@pytest.fixture(scope="module")
def area_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("area") / "run"
    return out, simulate(AREA, out)


@pytest.fixture(scope="module")
def fence_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict]:
    out = tmp_path_factory.mktemp("fence") / "run"
    return out, simulate(FENCE, out)


# ---------------------------------------------------------------- area patrol


def test_area_patrol_run_directory(area_run: tuple[Path, dict]) -> None:
    out, s = area_run
    for name in ("config.yaml", "roadmap.json", "trace.jsonl", "metrics.csv", "report.html"):
        assert (out / name).is_file(), name
    assert s["mission"] == "area-patrol" and s["robots"] == 4
    for key in (
        "uniformity",
        "average_frequency",
        "minimum_frequency",
        "average_idleness",
        "worst_idleness",
        "theorem5_interval",
        "intervals",
        "events",
        "losses",
    ):
        assert key in s, key
    assert s["collisions"] == 0 and s["stuck"] is False and s["processes"] == 1
    assert s["wall_s"] > 0 and len(s["events"]) == 3 and len(s["losses"]) == 1
    # before the first disturbance every cell is visited every L/k (Theorem 5)
    before = s["phases"]["before"]
    assert before["intervals_min"] == pytest.approx(s["theorem5_interval"])
    assert before["intervals_max"] == pytest.approx(s["theorem5_interval"])
    rows = visits(out)
    assert rows and {r["robot"] for r in rows} == {"0", "1", "2", "3"}
    assert all(len(r["cell_or_point"].split(",")) == 2 for r in rows)


def test_area_patrol_trace_moves_along_roadmap_edges(area_run: tuple[Path, dict]) -> None:
    out, s = area_run
    roadmap = json.loads((out / "roadmap.json").read_text())
    ids = {n["id"] for n in roadmap["nodes"]}
    assert sum(n["patrolled"] for n in roadmap["nodes"]) == s["covered_cells"]
    edges = {(e["source"], e["target"]) for e in roadmap["edges"]}
    if not roadmap["directed"]:
        edges |= {(b, a) for a, b in edges}
    lines = (out / "trace.jsonl").read_text().splitlines()
    header = json.loads(lines[0])
    assert header["type"] == "header" and set(header["robots"]) == {"0", "1", "2", "3"}
    frames = [json.loads(line) for line in lines[1:]]
    assert len(frames) == s["frames"] and [f["cycle"] for f in frames] == list(range(len(frames)))
    assert {r: v["start"] for r, v in header["robots"].items()} == frames[0]["pos"]
    for a, b in zip(frames, frames[1:], strict=False):
        seen = [v for v in b["pos"].values() if v is not None]
        assert len(seen) == len(set(seen)), f"two robots on one vertex at {b['cycle']}"
        for r, v in b["pos"].items():
            u = a["pos"][r]
            if v is None or u is None:
                assert v is None, f"robot {r} reappears at {b['cycle']}"
                continue
            assert v in ids and (u == v or (u, v) in edges), (r, b["cycle"], u, v)
    lost = [r for r, v in frames[-1]["pos"].items() if v is None]
    assert lost == ["0"]  # the default config loses robot 0


def test_area_patrol_config_yaml_repeats_the_run(
    area_run: tuple[Path, dict], tmp_path: Path
) -> None:
    out, s = area_run
    again = simulate(str(out / "config.yaml"), tmp_path / "again")
    assert same_figures(s, again)
    assert (out / "trace.jsonl").read_text() == (tmp_path / "again" / "trace.jsonl").read_text()


def test_area_patrol_top_level_robots_count(tmp_path: Path) -> None:
    cfg = yaml.safe_load(Path(AREA).read_text())
    del cfg["area_patrol"]["robots"]
    cfg["area_patrol"].update(losses=[], generate_events={"count": 0}, laps=1)
    path = tmp_path / "area.yaml"
    path.write_text(yaml.safe_dump(cfg))
    s = simulate(str(path), tmp_path / "run", "--set", "robots.count=3")
    assert s["robots"] == 3 and s["collisions"] == 0 and s["uniformity"] == pytest.approx(0)


def test_area_patrol_unknown_key_is_one_line(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    cfg = yaml.safe_load(Path(AREA).read_text())
    cfg["area_patrol"]["robts"] = 3
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(cfg))
    assert main(["simulate", str(path), "--out", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "area_patrol.robts" in err[0] and "unknown key" in err[0]
    assert not (tmp_path / "run" / "summary.json").exists()


@pytest.mark.parametrize(
    ("setting", "named"),
    [
        ("area_patrol.seed=3", "area_patrol.seed"),
        ("area_patrol.robots.count=0", "area_patrol.robots.count"),
        ("robots.count=7", "robots.count"),
        ("area_patrol=", "area_patrol"),
    ],
)
def test_area_patrol_bad_section(
    setting: str, named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", AREA, "--out", str(tmp_path), "--set", setting]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"'{named}'" in err[0]


# ---------------------------------------------------------------- fence patrol


def test_fence_patrol_run_directory(fence_run: tuple[Path, dict]) -> None:
    out, s = fence_run
    for name in ("config.yaml", "metrics.csv", "report.html"):
        assert (out / name).is_file(), name
    assert s["mission"] == "fence-patrol" and s["robots"] == 3 and s["overlap"] == 1
    for key in (
        "avg_interval",
        "max_interval",
        "std_interval",
        "std_frequency",
        "avg_frequency",
        "min_frequency",
        "average_idleness",
        "worst_idleness",
        "predicted",
        "old_model",
        "points",
        "segments",
    ):
        assert key in s, key
    assert s["collisions"] == 0 and s["illegal_moves"] == 0
    assert s["stuck"] is False and s["processes"] == 1 and s["cycles"] == 3
    assert [p["at"] for p in s["points"]] == [0.45, 2.25, 2.55, 2.85]
    rows = visits(out)
    # o = 1: each robot shuttles in its own 1.80 m segment, so only it visits its points
    for r in rows:
        at = float(r["cell_or_point"])
        assert int(r["robot"]) == int(at // 1.8) + 1, r
    assert {r["cell_or_point"] for r in rows} == {"0.45", "2.25", "2.55", "2.85"}
    times = [float(r["time"]) for r in rows]
    assert times == sorted(times)


def test_fence_patrol_scores_the_run_it_writes(fence_run: tuple[Path, dict]) -> None:
    """The written trajectory is the one ``run_overlap`` scores (same noise draw)."""
    out, s = fence_run
    cfg = load_config(out / "config.yaml")
    sec, exp = fence_config(cfg, out)
    trajectory = run_trajectory(exp, sec.overlap)
    score = fexp.run_overlap(exp, sec.overlap)
    points = np.asarray(exp.points)
    for k, p in enumerate(score.points):
        mine = [
            x
            for c in range(1, trajectory.cycles)
            for x in cycle_intervals(trajectory, points, c)[k]
        ]
        assert np.mean(mine) == pytest.approx(p.observed_mean, rel=1e-12)
        assert s["points"][k]["observed_mean"] == pytest.approx(p.observed_mean, rel=1e-12)
    # visits.csv holds every visit: its intervals at the first point match the measured ones
    at = [float(r["time"]) for r in visits(out) if r["cell_or_point"] == "0.45"]
    lo, hi = trajectory.releases[1], trajectory.releases[-1]
    measured = [b - a for a, b in zip(at, at[1:], strict=False) if lo <= b < hi]
    assert np.mean(measured) == pytest.approx(s["points"][0]["observed_mean"], abs=1e-5)


def test_fence_patrol_without_noise_matches_the_model(tmp_path: Path) -> None:
    s = simulate(FENCE, tmp_path / "run", "--set", "fence_patrol.noise=")
    assert s["noise"] is None and s["collisions"] == 0
    assert s["period"] == pytest.approx(s["predicted_period"], rel=1e-9)
    for key in ("avg_interval", "max_interval", "std_interval"):
        assert s[key] == pytest.approx(s["predicted"][key], rel=1e-9), key
    for p in s["points"]:
        assert p["error"]["new"] == pytest.approx(0, abs=1e-9) and "z_test" not in p


def test_fence_patrol_overlap_two_and_repeat(fence_run: tuple[Path, dict], tmp_path: Path) -> None:
    out, s = fence_run
    assert same_figures(s, simulate(str(out / "config.yaml"), tmp_path / "again"))
    two = simulate(FENCE, tmp_path / "o2", "--set", "fence_patrol.overlap=2")
    assert two["overlap"] == 2 and two["collisions"] == 0 and two["illegal_moves"] == 0


@pytest.mark.parametrize(
    ("setting", "named"),
    [
        ("fence_patrol.lenght=3", "fence_patrol.lenght"),
        ("fence_patrol.overlap=4", "fence_patrol.overlap"),
        ("fence_patrol.noise.speed=x", "fence_patrol.noise.speed"),
        ("robots.count=5", "robots.count"),
    ],
)
def test_fence_patrol_bad_section(
    setting: str, named: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["simulate", FENCE, "--out", str(tmp_path), "--set", setting]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"'{named}'" in err[0]
