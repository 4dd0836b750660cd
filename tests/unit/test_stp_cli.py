"""``netguide stp plan`` / ``simulate``: exit codes, JSON fields, run directory."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from netguide.launch.cli.main import main

DATA = Path(__file__).parents[1] / "data" / "stp"
MAP = str(DATA / "tiny-6-6.map")
PLAN_FIELDS = {
    "world",
    "method",
    "length",
    "cycle",
    "stc_length",
    "lower_bound",
    "covered_cells",
    "free_cells",
    "frequency",
}
INIT_FIELDS = {"starts", "assignment", "bottleneck"}


def run_json(capsys, *argv):
    assert main(["stp", "plan", *argv, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_plan_json_fields(capsys):
    out = run_json(capsys, "--map", MAP, "--robots", "3")
    assert set(out) >= PLAN_FIELDS and not INIT_FIELDS & set(out)
    assert out["world"] in ("cw", "ccw") and out["method"] == "stc"
    assert out["length"] == 36 and len(out["cycle"]) == 36
    assert out["lower_bound"] is None
    assert out["covered_cells"] == out["free_cells"] == 36
    assert out["frequency"] == pytest.approx(3 / 36)


def test_plan_positions_and_exact(capsys, tmp_path):
    rng = np.random.default_rng(5)
    layers = {
        k: rng.integers(1, 5, (6, 6)).astype(float) for k in ("north", "south", "east", "west")
    }
    np.savez(tmp_path / "c.npz", **layers)
    out = run_json(
        capsys,
        "--map",
        MAP,
        "--costs",
        str(tmp_path / "c.npz"),
        "--positions",
        "0,0;5,5",
        "--exact",
        "--time-limit",
        "10",
    )
    assert set(out) >= PLAN_FIELDS | INIT_FIELDS
    assert out["method"] == "exact" and out["lower_bound"] == pytest.approx(out["length"])
    assert out["length"] <= out["stc_length"]
    assert set(out["assignment"]) == {"0", "1"}
    assert len(out["starts"]) == 2
    assert sorted(map(tuple, out["assignment"].values())) == sorted(map(tuple, out["starts"]))
    # the closing move is counted
    costs = {"north": (0, -1), "south": (0, 1), "east": (1, 0), "west": (-1, 0)}
    total = 0.0
    cyc = out["cycle"]
    for (x, y), (u, v) in zip(cyc, cyc[1:] + cyc[:1], strict=True):
        d = next(k for k, dd in costs.items() if dd == (u - x, v - y))
        total += layers[d][y, x]
    assert total == pytest.approx(out["length"])


def test_plan_human_output(capsys):
    assert main(["stp", "plan", "--map", MAP, "--positions", "1,1;4,4;0,5"]) == 0
    assert "bottleneck" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--map", "no/such.map"], "no/such.map"),
        (["--map", MAP, "--positions", "1,x"], "--positions"),
        (["--map", MAP, "--positions", "9,9"], "not a free cell"),
        (["--map", MAP, "--positions", "1,1;1,1"], "same cell"),
        (["--map", MAP, "--robots", "2", "--positions", "1,1"], "--robots"),
        (["--map", MAP, "--time-limit", "3"], "--time-limit"),
        (["--map", MAP, "--costs", "missing.npz"], "--costs"),
        (["--map", str(DATA / "split-2-6.map")], "separate areas"),
    ],
)
def test_plan_bad_input_exits_2_with_one_line(capsys, argv, needle):
    assert main(["stp", "plan", *argv]) == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


def test_plan_largest_component_is_explicit(capsys):
    out = run_json(capsys, "--map", str(DATA / "split-2-6.map"), "--component", "largest")
    assert out["covered_cells"] == 4 and out["free_cells"] == 8


def test_simulate_writes_run_directory(tmp_path, capsys):
    cfg = tmp_path / "patrol.yaml"
    cfg.write_text(
        f"map: {MAP}\nrobots: {{positions: [[0, 0], [5, 5], [2, 3]]}}\n"
        "events:\n  - {at: [2, 2], time: 10, handle: 3, deadline: 100}\n"
        "losses:\n  - {robot: 1, time: 200}\n"
    )
    out = tmp_path / "run"
    assert main(["stp", "simulate", str(cfg), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "uniformity",
        "average_frequency",
        "minimum_frequency",
        "average_idleness",
        "worst_idleness",
        "exploration_time",
        "intervals",
        "events",
        "losses",
        "collisions",
    ):
        assert key in summary
    assert summary["collisions"] == 0 and summary["mission"] == "area-patrol"
    assert summary["events"][0]["kind"] == "cooperate"
    assert summary["events"][0]["handled_on_time"] is True
    assert summary["losses"][0]["within_bound"] is True
    assert summary["phases"]["before"]["interval_std"] == pytest.approx(0.0, abs=1e-9)
    with (out / "visits.csv").open() as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["time", "robot", "cell_or_point"] and len(rows) > 100
    assert (out / "config.yaml").exists()


def test_simulate_default_config(tmp_path):
    assert main(["stp", "simulate", "--out", str(tmp_path / "d"), "--robots", "3"]) == 0
    assert json.loads((tmp_path / "d" / "summary.json").read_text())["collisions"] == 0


def test_simulate_bad_config_exits_2(tmp_path, capsys):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(f"map: {MAP}\nrobts: 3\n")
    assert main(["stp", "simulate", str(cfg), "--out", str(tmp_path / "x")]) == 2
    assert "robts" in capsys.readouterr().err
    cfg.write_text(f"map: {MAP}\nevents:\n  - {{at: [9, 9], time: 1, handle: 1, deadline: 5}}\n")
    assert main(["stp", "simulate", str(cfg), "--out", str(tmp_path / "x")]) == 2
    assert "events" in capsys.readouterr().err


@pytest.mark.parametrize("seed", [0, 1])
def test_plan_matches_brute_force_on_random_6x6(tmp_path, capsys, seed):
    from test_stp_exact import brute_force_min
    from test_stp_stc import spanning_trees, walk_cost

    from netguide.patrol.area.blocks import build_block_graph
    from netguide.patrol.area.cycle import World
    from netguide.patrol.area.grid import CostLayers, grid_from_array
    from netguide.patrol.area.stc import stc_cycle

    rng = np.random.default_rng(seed)
    holes = ((int(rng.integers(0, 3)), int(rng.integers(0, 3))),) if seed else ()
    free = np.ones((6, 6), bool)
    for bx, by in holes:
        free[2 * by : 2 * by + 2, 2 * bx : 2 * bx + 2] = False
    rows = ["".join("." if v else "@" for v in row) for row in free]
    (tmp_path / "g.map").write_text(
        "type octile\nheight 6\nwidth 6\nmap\n" + "\n".join(rows) + "\n"
    )
    layers = {
        k: rng.integers(1, 6, (6, 6)).astype(float) for k in ("north", "south", "east", "west")
    }
    np.savez(tmp_path / "c.npz", **layers)
    costs = CostLayers(layers["north"], layers["south"], layers["east"], layers["west"])
    graph = build_block_graph(grid_from_array(free))
    best_stc = min(
        walk_cost(list(stc_cycle(graph, tree, costs, w).cells), costs)
        for tree in spanning_trees(graph.blocks, graph.edges)
        for w in World
    )
    base = ["--map", str(tmp_path / "g.map"), "--costs", str(tmp_path / "c.npz")]
    assert run_json(capsys, *base)["length"] == pytest.approx(best_stc)
    exact = run_json(capsys, *base, "--exact", "--time-limit", "20")
    assert exact["length"] == pytest.approx(brute_force_min((6, 6), holes, costs))
