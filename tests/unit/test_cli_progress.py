"""The command line's progress lines, pointers, capacity check, defaults and the resolved
config (docs/interfaces.md, "Progress"; docs/runtime.md, "Capacity"; docs/configs.md)."""

from __future__ import annotations

import io
from pathlib import Path

import pytest
import yaml

from netguide.launch.bench.cells import seeds_per_cell
from netguide.launch.cli.final import final_lines
from netguide.launch.cli.main import main
from netguide.launch.config.model import dump_config, load_config
from netguide.launch.deploy import capacity
from netguide.launch.deploy.capacity import Limit, cause_in_log, check_processes
from netguide.launch.errors import InputError
from netguide.launch.progress import Reporter, cycle_text, reporter, reporting


class _Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_a_piped_reporter_writes_a_plain_line_every_period() -> None:
    clock, buf = _Clock(), io.StringIO()
    rep = Reporter(buf, every_s=10.0, clock=clock)
    assert not rep.tty
    for t in (0.0, 5.0, 11.0, 15.0, 22.0):
        clock.t = t
        rep.step(f"cycle {int(t)}/30")
    rep.done()
    assert buf.getvalue().splitlines() == ["cycle 11/30  elapsed 11 s", "cycle 22/30  elapsed 22 s"]


def test_a_terminal_reporter_redraws_one_line() -> None:
    clock, buf = _Clock(), _Tty()
    rep = Reporter(buf, clock=clock)
    assert rep.tty
    rep.step("cycle 1/3  arrived 0/2")
    clock.t = 1.0
    rep.step("cycle 2/3")
    rep.note("done")
    text = buf.getvalue()
    assert text.startswith("\rcycle 1/3  arrived 0/2  elapsed 0 s\rcycle 2/3  elapsed 1 s")
    assert text.endswith("\ndone\n")
    # the shorter line blanks what is left of the longer one
    second = text.split("\r")[2].split("\n")[0]
    assert len(second) == len("cycle 1/3  arrived 0/2  elapsed 0 s")


def test_quiet_writes_nothing_and_is_the_default_outside_the_command_line() -> None:
    buf = io.StringIO()
    rep = Reporter(buf, every_s=0.0, quiet=True)
    rep.note("starting 3 processes")
    rep.step("cycle 1/2", force=True)
    assert buf.getvalue() == ""
    assert not reporter().active
    loud = Reporter(buf, every_s=0.0)
    with reporting(loud):
        assert reporter() is loud
    assert not reporter().active


def test_cycle_text() -> None:
    assert (
        cycle_text(3, 10, arrived="1/2", planning="5 ms")
        == "cycle 3/10  arrived 1/2  planning 5 ms"
    )
    assert cycle_text(3, None, patrol_time="1/9") == "cycle 3  patrol time 1/9"


def test_final_lines_name_the_folder_and_its_page(tmp_path: Path) -> None:
    buf = io.StringIO()
    final_lines("figures", tmp_path, stream=buf)
    assert buf.getvalue().splitlines() == ["figures", f"run directory: {tmp_path}"]
    (tmp_path / "report.html").write_text("<html></html>")
    buf = io.StringIO()
    final_lines(None, tmp_path, what="bench folder", stream=buf)
    assert buf.getvalue().splitlines() == [
        f"bench folder: {tmp_path}",
        f"page: {tmp_path / 'report.html'}",
    ]


# -- capacity -------------------------------------------------------------------------------


def test_capacity_is_the_tightest_limit_of_the_machine(monkeypatch: pytest.MonkeyPatch) -> None:
    lims = capacity.limits()
    assert lims and all(lim.processes >= 0 and lim.why for lim in lims)
    assert capacity.process_limit().processes == min(lim.processes for lim in lims)
    assert any("Zenoh router" in lim.why for lim in lims)
    monkeypatch.setattr(capacity, "limits", lambda: [Limit(7, "why"), Limit(3, "the reason")])
    check_processes(3, "1 node, 2 robots")
    with pytest.raises(InputError) as err:
        check_processes(4, "1 node, 3 robots")
    assert str(err.value) == (
        "1 node, 3 robots: 4 processes, more than this machine can run: at most 3 (the reason)"
    )


def test_a_run_beyond_capacity_is_refused_before_anything_starts(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "run"
    assert main(["run", "--set", "robots.count=100000", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert err[0].startswith("netguide: error: sensors.count 25 + robots.count 100000: ")
    assert "100025 processes" in err[0] and "at most" in err[0]
    assert not out.exists()


def test_the_cause_is_the_last_line_of_the_log(tmp_path: Path) -> None:
    log = tmp_path / "robot-3.log"
    log.write_text("Traceback (most recent call last):\n  ...\nzenoh.ZError: Unable to connect\n\n")
    assert cause_in_log(log) == "zenoh.ZError: Unable to connect"
    assert cause_in_log(tmp_path / "missing.log") is None


# -- defaults and the resolved config --------------------------------------------------------


def test_an_empty_config_is_the_built_in_default(tmp_path: Path) -> None:
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    cfg = load_config(empty)
    assert cfg == load_config(None)
    assert (cfg.mission, cfg.sensors.count, cfg.robots.count) == ("navigate", 25, 50)
    assert cfg.roadmap.generator == "dense-grid" and cfg.robots.on_arrival == "exit"


def test_the_resolved_config_leaves_out_the_alternatives_not_selected(tmp_path: Path) -> None:
    cfg = load_config(None)
    data = yaml.safe_load(dump_config(cfg))
    assert data["roadmap"] == {"generator": "dense-grid"}
    assert "area_patrol" not in data and "fence_patrol" not in data
    assert data["robots"]["count"] == 50 and "planner" in data and "security" in data
    back = tmp_path / "config.yaml"
    back.write_text(dump_config(cfg))
    assert load_config(back) == cfg
    grid = load_config(None, ["roadmap.generator=grid", "roadmap.width=8"])
    assert yaml.safe_load(dump_config(grid))["roadmap"] == {
        "generator": "grid",
        "width": 8,
        "height": 16,
        "obstacles": 0.0,
        "connectivity": 4,
    }
    mapped = load_config(None, ["roadmap.generator=", "roadmap.file=x.map"])
    assert yaml.safe_load(dump_config(mapped))["roadmap"] == {"file": "x.map"}


def test_a_roadmap_override_keeps_the_default_generator() -> None:
    cfg = load_config(None, ["roadmap.width=20"])
    assert cfg.roadmap.generator == "dense-grid" and cfg.roadmap.width == 20
    assert load_config(None, ["roadmap.file=x.map"]).roadmap.generator is None
    with pytest.raises(InputError, match="only one of roadmap.generator and roadmap.file"):
        load_config(None, ["roadmap.file=x.map", "roadmap.generator=grid"])


# -- bench folders ---------------------------------------------------------------------------


def test_the_bench_header_counts_the_seeds_each_cell_ran() -> None:
    rows = [
        {"group": "dense-grid", "sensors": 25, "robots": 25, "penalty": True, "seed": 1},
        {"group": "dense-grid", "sensors": 25, "robots": 25, "penalty": True, "seed": 2},
        {"group": "dense-grid", "sensors": 25, "robots": 50, "penalty": True, "seed": 1},
        {"group": "dense-grid", "sensors": 25, "robots": 50, "penalty": True, "seed": 2},
        {"group": "sparse-urban", "sensors": 16, "robots": 25, "penalty": True, "seed": 1},
    ]
    assert seeds_per_cell(rows) == "2 seeds (1, 2) in 2 cells; 1 seed (1) in 1 cell"


def test_a_bench_writes_under_runs_by_default(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from argparse import Namespace

    from netguide.launch.cli.bench import bench_out

    monkeypatch.chdir(tmp_path)
    args = Namespace(out=None)
    out = bench_out(args, "quick")
    assert out.parent == Path("runs") and out.name.startswith("bench-quick-")
    assert bench_out(args, "quick") == out  # set once
    assert bench_out(Namespace(out=tmp_path / "b"), "quick") == tmp_path / "b"


def test_a_forked_worker_reports_nothing() -> None:
    import os

    loud = Reporter(io.StringIO(), every_s=0.0)
    with reporting(loud):
        assert reporter() is loud
        loud.pid = os.getpid() + 1  # as seen from a process forked after it was made
        assert not reporter().active
