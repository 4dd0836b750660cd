"""The run pages in a real browser (docs/interfaces.md "Report pages"): headless Chromium opens
each mission's page, steps the replay ``K`` times (``#step=K``), and the robots it drew (the
``#drawn`` element, written from the circles' own attributes) sit where the run's files put
them at that frame; the browser's network log shows no request from the page.

Outside CI the test skips when Chromium is missing; with ``CI=true`` a missing browser fails.
"""

from __future__ import annotations

import html
import json
import math
import os
import re
import shutil
import subprocess
from importlib import resources
from pathlib import Path
from typing import Any

import pytest

from netguide.launch.cli.main import main
from netguide.launch.output.report import write_report

CHROMIUM = shutil.which("chromium")
DEFAULTS = resources.files("netguide.launch").joinpath("defaults")
FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
)
K = 5
DRAWN_RE = re.compile(r'<pre id="drawn"[^>]*>(.*?)</pre>', re.S)
DATA_RE = re.compile(r"<script type=.application/json. id=.run-data.>(.*?)</script>", re.S)


@pytest.fixture(scope="module")
def browser() -> str:
    if CHROMIUM is None:
        if os.environ.get("CI") == "true":
            pytest.fail("CI=true and no chromium on PATH: .ci/run installs it (apt-get)")
        pytest.skip("no chromium on PATH (apt-get install chromium); the browser test needs it")
    return CHROMIUM


def open_page(chromium: str, page: Path, fragment: str, tmp: Path) -> tuple[str, list[str]]:
    """The DOM after the page's script ran, and the URLs the page itself requested."""
    tmp.mkdir(parents=True, exist_ok=True)
    netlog = tmp / "net.json"
    proc = subprocess.run(
        [
            chromium,
            *FLAGS,
            f"--user-data-dir={tmp / 'profile'}",
            f"--log-net-log={netlog}",
            "--dump-dom",
            page.as_uri() + fragment,
        ],
        capture_output=True,
        text=True,
        timeout=90,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    log = json.loads(netlog.read_text())
    kinds = {v: k for k, v in log["constants"]["logEventTypes"].items()}
    requested = [
        e["params"]["url"]
        for e in log["events"]
        if kinds.get(e["type"]) == "URL_REQUEST_START_JOB"
        # the page's own requests carry its file:// isolation key; the browser's chatter not
        and str(e["params"].get("network_isolation_key", "")).startswith("file://")
        and not str(e["params"].get("url", "")).startswith("file:")
    ]
    return proc.stdout, requested


def drawn(dom: str) -> dict[str, Any]:
    m = DRAWN_RE.search(dom)
    assert m is not None, "the page wrote no #drawn state: its script did not run"
    state: dict[str, Any] = json.loads(html.unescape(m.group(1)))
    return state


def page_data(page: Path) -> dict[str, Any]:
    m = DATA_RE.search(page.read_text())
    assert m is not None
    data: dict[str, Any] = json.loads(m.group(1))
    return data


def trace_frames(run: Path) -> list[dict[str, int | None]]:
    lines = run.joinpath("trace.jsonl").read_text().splitlines()
    return [json.loads(ln)["pos"] for ln in lines[1:] if ln.strip()]


def check_graph_page(run: Path, state: dict[str, Any], k: int = K) -> None:
    """Every robot drawn on the trace's vertex of the frame ``k`` steps after the first one
    with a robot, at that vertex's place on the map (the map an affine image of
    roadmap.json's coordinates, y flipped)."""
    frames = trace_frames(run)
    first = next(f for f, pos in enumerate(frames) if any(v is not None for v in pos.values()))
    assert state["frame"] == first + k
    want = frames[first + k]
    data = page_data(run / "report.html")
    nodes = {str(nd["id"]): nd for nd in json.loads((run / "roadmap.json").read_text())["nodes"]}
    at = {v: (data["xs"][i], data["ys"][i]) for i, v in enumerate(data["vid"])}
    a, b = nodes[data["vid"][0]], max(nodes.values(), key=lambda nd: nd["x"] - nd["y"])
    sx = (at[str(b["id"])][0] - at[str(a["id"])][0]) / ((b["x"] - a["x"]) or 1.0)
    on = 0
    assert len(state["robots"]) == len(want)
    for robot, v, cx, cy in state["robots"]:
        expect = want[robot]
        assert v == (None if expect is None else str(expect)), f"robot {robot}"
        if expect is None:
            continue
        on += 1
        nd = nodes[str(expect)]
        assert math.isclose(cx, at[str(expect)][0], abs_tol=0.06)
        assert math.isclose(cy, at[str(expect)][1], abs_tol=0.06)
        assert math.isclose(cx - at[str(a["id"])][0], sx * (nd["x"] - a["x"]), abs_tol=0.1)
        assert math.isclose(cy - at[str(a["id"])][1], -sx * (nd["y"] - a["y"]), abs_tol=0.1)
    assert on > 0


def fence_position(legs: list[dict[str, Any]], t: float) -> float:
    """Linear within a leg, standing between legs (the page's drawing rule), written anew."""
    legs = sorted(legs, key=lambda g: g["depart"])
    where = legs[0]["start"]
    for g in legs:
        if g["depart"] <= t <= g["arrive"] and g["arrive"] > g["depart"]:
            return float(
                g["start"]
                + (g["end"] - g["start"]) * (t - g["depart"]) / (g["arrive"] - g["depart"])
            )
        if g["arrive"] < t:
            where = g["end"]
    return float(where)


def check_fence_page(run: Path, state: dict[str, Any]) -> None:
    traj = json.loads((run / "trajectory.json").read_text())
    data = page_data(run / "report.html")
    end = max(g["arrive"] for g in traj["legs"])
    n = min(400, math.ceil(end) + 1)
    assert state["frame"] == K and len(data["frames"]) == n
    t = K * end / (n - 1)
    line = data["line"]
    assert len(state["robots"]) == traj["robots"]
    for robot, mm, cx, cy in state["robots"]:
        x = fence_position([g for g in traj["legs"] if str(g["robot"]) == robot], t)
        assert abs(mm - x * 1000) <= 1.0, f"robot {robot}: drawn {mm} mm, trajectory {x * 1000:.1f}"
        assert math.isclose(
            cx, line["x0"] + (line["x1"] - line["x0"]) * x / line["len"], abs_tol=0.1
        )
        assert cy > line["y"] - 1e-9


def simulate(out: Path, *args: str) -> Path:
    assert main(["simulate", *args, "--out", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def runs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("pages")
    return {
        "navigate": simulate(base / "nav", "--set", "robots.count=30"),
        "area": simulate(base / "area", str(DEFAULTS.joinpath("area-patrol.yaml"))),
        "fence": simulate(base / "fence", str(DEFAULTS.joinpath("fence-patrol.yaml"))),
    }


@pytest.mark.parametrize("mission", ["navigate", "area", "fence"])
def test_page_draws_the_run_after_k_steps(
    browser: str, runs: dict[str, Path], mission: str, tmp_path: Path
) -> None:
    run = runs[mission]
    dom, requested = open_page(browser, run / "report.html", f"#step={K}", tmp_path)
    state = drawn(dom)
    if mission == "fence":
        check_fence_page(run, state)
    else:
        check_graph_page(run, state)
    assert requested == []


def test_the_network_check_sees_a_request(browser: str, tmp_path: Path) -> None:
    """The control: a page that does load from the network is caught."""
    page = tmp_path / "leaky.html"
    page.write_text("<html><body><img src='http://127.0.0.1:9/x.png'></body></html>")
    _, requested = open_page(browser, page, "", tmp_path / "b")
    assert requested == ["http://127.0.0.1:9/x.png"]


def big_run(d: Path, robots: int = 250, cycles: int = 300) -> Path:
    """A synthetic navigation run: a 40x40 grid, robots entering in waves and walking east."""
    d.mkdir(parents=True)
    w = 40
    nodes = [{"id": y * w + x, "x": float(x), "y": float(y)} for y in range(w) for x in range(w)]
    edges = [{"source": v, "target": v + 1} for v in range(w * w) if v % w < w - 1]
    edges += [{"source": v, "target": v + w} for v in range(w * (w - 1))]
    (d / "roadmap.json").write_text(json.dumps({"directed": False, "nodes": nodes, "edges": edges}))
    rows = [r % w for r in range(robots)]
    enter = [(r // w) * 40 for r in range(robots)]
    header = {
        "type": "header",
        "robots": {
            str(r): {"start": rows[r] * w, "goal": rows[r] * w + w - 1} for r in range(robots)
        },
        "sensors": {},
    }
    lines = [json.dumps(header)]
    for c in range(cycles):
        pos = {}
        for r in range(robots):
            k = c - enter[r]
            pos[str(r)] = rows[r] * w + k if 0 <= k < w else None
        lines.append(json.dumps({"cycle": c, "pos": pos}))
    (d / "trace.jsonl").write_text("\n".join(lines) + "\n")
    (d / "summary.json").write_text(json.dumps({"mission": "navigate", "robots": robots}))
    return d


@pytest.mark.parametrize("k", [K, 250])
def test_a_250_robot_300_cycle_page_is_small_and_steps(
    browser: str, tmp_path: Path, k: int
) -> None:
    """A page of a generated trace of 250 robots x 300 cycles (a real run of that size takes
    minutes: docs/interfaces.md "Report pages" gives its size), stepped early and late."""
    run = big_run(tmp_path / "big")
    page = write_report(run)
    assert page.stat().st_size < 10_000_000
    assert len(page_data(page)["frames"]) == 300 and len(page_data(page)["ids"]) == 250
    dom, requested = open_page(browser, page, f"#step={k}", tmp_path / "b")
    check_graph_page(run, drawn(dom), k)
    assert requested == []


def test_a_bench_page_opens_and_draws(browser: str, tmp_path: Path) -> None:
    """A bench page from a stubbed set of rows (the page writer of every bench): the browser
    draws every plotted point with a size on screen, shows the tables of bench.md, and
    requests nothing."""
    from netguide.launch.bench.navigate import Options, write_outputs
    from netguide.launch.bench.plots import navigate_plots
    from netguide.launch.output.bench_page import BenchHead, write_bench_page

    rows = [
        {"suite": "paper", "group": "dense-grid", "env": "dense-grid", "sensors": 25,
         "robots": n, "penalty": True, "seed": s, "solved": True, "stuck": False, "arrived": n,
         "cycles": 40, "makespan": 39 + s, "makespan_lb": 20, "path_ratio": 1.1 + 0.01 * n,
         "soc_over_lb": 1.2, "moves_over_lb": 1.1, "deadlocks": 0, "enforcements": 1,
         "collisions": 0, "planning_p50_ms": 90.0, "planning_p95_ms": 200.0, "wall_s": 3.0}
        for n in (25, 50, 75)
        for s in (1, 2)
    ]  # fmt: skip
    out = tmp_path / "bench"
    write_outputs(out, "paper", rows, opt=Options(seeds=2, jobs=1), wall=1.0)
    plots = navigate_plots(rows)
    page = write_bench_page(out, BenchHead(suite="paper", command="c", seeds="2"), plots)
    dom, requested = open_page(browser, page, "", tmp_path / "b")
    state = drawn(dom)
    points = sum(svg.count("<circle") for svg in plots)  # our means and the seed's figures
    assert state["charts"] == len(plots) == 2
    assert state["points"] == points == 2 * 3 + 2
    assert "ours, 25 sensors, penalty on: 75, 1.85" in state["titles"]
    assert state["tables"] == 1
    assert requested == []
