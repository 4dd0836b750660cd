"""``netguide profile``: the figures from a synthetic ``profile.csv`` (the critical path picks
the node and phase that held the cycle up; CPU, run-queue and waiting split), and one error
line for a directory that is not a profiled run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from netguide.launch.cli.main import main
from netguide.launch.output.profile_log import PROFILE_CSV, NodeLog
from netguide.launch.output.rundir import RunDir
from netguide.launch.profile import ProfileError, critical_path, holder, load, profile
from netguide.nodes.protocol import PHASES
from netguide.runtime.wire.messages import Metrics

T0 = 1_800_000_000.0
#: a line of three nodes: 0 - 1 - 2
LINE = [(1,), (0, 2), (1,)]


def _metrics(node: int, wall: dict[str, float], cpu: dict[str, float], **more: float) -> Metrics:
    """Every phase 1 ms (0.5 of them CPU) unless ``wall`` / ``cpu`` say otherwise."""
    walls = {ph: wall.get(ph, 1.0) for ph in PHASES}
    prof = {f"cpu.{ph}": cpu.get(ph, 0.5) for ph in PHASES}
    prof.update({f"runq.{ph}": 0.0 for ph in PHASES})
    prof.update({"start_s": T0, "rounds": 3.0, "cut": 0.0, "process_cpu": 20.0})
    prof.update(more)
    return Metrics(
        run="r",
        cycle=0,
        phase="metrics",
        src=f"node/{node}",
        seq=0,
        phase_ms=walls,
        iterations=2,
        converged=node != 2,
        messages={"maxplus": 4},
        bytes={"maxplus": 1000 * (node + 1)},
        busy_ms=sum(walls.values()),
        profile=prof,
    )


def _cycle() -> dict[str, Metrics]:
    """Node 1 computes 45 ms of its 50 ms max-plus (2 ms waiting for a core); node 0 waits
    for it (52 ms, 1 ms CPU) and ends the cycle last with a long follow."""
    return {
        "node/0": _metrics(0, {"maxplus": 52.0, "follow": 10.0}, {"maxplus": 1.0}),
        "node/1": _metrics(1, {"maxplus": 50.0}, {"maxplus": 45.0}, **{"runq.maxplus": 2.0}),
        "node/2": _metrics(2, {}, {}),
    }


def _run_dir(tmp_path: Path, cycles: int = 2) -> Path:
    log = NodeLog(LINE)
    for c in range(cycles):
        log.add(c, _cycle(), planning_ms=80.0 + c)
    rd = RunDir(tmp_path / "run")
    log.write(rd)
    rd.write_json("summary.json", {"cycles": cycles, "runtime": {"cycle": "lockstep"}})
    return rd.path


def test_the_critical_path_goes_through_the_node_that_computed(tmp_path: Path) -> None:
    cycles = load(_run_dir(tmp_path))
    path = critical_path(cycles[0])
    # it starts at node 0's follow (the last to end) ...
    assert (path[0].node, path[0].phase) == (0, "follow")
    # ... and spans the whole cycle: node 0's follow ends 71 ms after the common start
    assert sum(sg.ms for sg in path) == pytest.approx(71.0)
    h = holder(path)
    assert h is not None and (h.node, h.phase) == (1, "maxplus")
    # node 1's stretch: from node 2's last max-plus message (4 ms) to its own end (53 ms)
    assert h.ms == pytest.approx(49.0)
    assert (h.cpu, h.runq, h.wait) == pytest.approx((45.0, 2.0, 2.0))
    # node 0's max-plus is on the path only after node 1's ended: 2 ms, not its 52
    mine = [sg for sg in path if (sg.node, sg.phase) == (0, "maxplus")]
    assert len(mine) == 1 and mine[0].ms == pytest.approx(2.0)


def test_the_profile_splits_the_slowest_node_and_counts_maxplus(tmp_path: Path) -> None:
    fig = profile(load(_run_dir(tmp_path)))
    assert fig["cycles"] == 2 and fig["nodes"] == 3
    assert fig["planning_ms"]["max"] == pytest.approx(81.0)
    mp = fig["phases"]["maxplus"]
    # the slowest node of max-plus is node 0, and it mostly waited
    assert mp["slowest_node"] == 0
    assert mp["wall_ms"]["p50"] == pytest.approx(52.0)
    assert (mp["cpu_ms_p50"], mp["wait_ms_p50"]) == pytest.approx((1.0, 51.0))
    cp = fig["critical_path"]
    assert cp["held_by"][0] == {"node": 1, "phase": "maxplus", "cycles": 2}
    assert cp["held_by_phase"] == {"maxplus": 2}
    assert fig["nodes_ms"]["1"]["on_path"] > fig["nodes_ms"]["2"]["on_path"]
    m = fig["maxplus"]
    assert m["rounds"] == {"mean": 3.0, "max": 3}
    assert m["converged_fraction"] == 0.0  # node 2 never converged
    assert m["messages_per_cycle"] == 12 and m["bytes_per_cycle"] == 6000
    assert m["bytes_per_message"] == pytest.approx(500.0)


def test_the_command_prints_the_table_and_json(tmp_path: Path, capsys) -> None:
    run = _run_dir(tmp_path)
    assert main(["profile", str(run)]) == 0
    text = capsys.readouterr().out
    assert "held everyone up" in text and "node/1 maxplus (2)" in text
    assert main(["profile", str(run), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["critical_path"]["held_by_phase"] == {"maxplus": 2}


def test_a_simulate_run_says_what_it_lacks(tmp_path: Path, capsys) -> None:
    rd = RunDir(tmp_path / "sim")
    rd.write_json("summary.json", {"cycles": 3})
    assert main(["profile", str(rd.path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no profile.csv" in err[0] and "simulate" in err[0]


@pytest.mark.parametrize(
    ("make", "says"),
    [
        (lambda p: p, "not a directory"),
        (lambda p: p.mkdir() or p, "not a run directory"),
    ],
)
def test_a_bad_directory_is_one_line(tmp_path: Path, capsys, make, says) -> None:
    target = make(tmp_path / "nothing")
    assert main(["profile", str(target)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and says in err[0]


def test_a_malformed_profile_names_the_line(tmp_path: Path) -> None:
    run = _run_dir(tmp_path, cycles=1)
    lines = (run / PROFILE_CSV).read_text().splitlines()
    assert ",52.0," in lines[1]
    lines[1] = lines[1].replace(",52.0,", ",-5,", 1)
    (run / PROFILE_CSV).write_text("\n".join(lines) + "\n")
    with pytest.raises(ProfileError, match="line 2"):
        load(run)
