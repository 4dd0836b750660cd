"""The runtime bench's rows and page without running them: every row of the seed grid is a
valid config of its cell, and the plot draws the series, the seed's figures and the floor."""

from __future__ import annotations

from netguide.launch.bench.scaling import GRIDS, line, markdown, plot, row_config
from netguide.launch.config.model import load_config


def test_the_seed_grid_spans_robots_and_sensors_and_every_row_loads() -> None:
    rows = GRIDS["seed"]
    dense = [r for r in rows if r.env == "dense-grid"]
    assert {r.robots for r in dense if r.sensors == 25} == {25, 50, 100, 250}
    assert {r.sensors for r in dense if r.robots == 100} == {16, 25, 36, 64}
    assert any((r.env, r.sensors, r.robots) == ("sparse-random", 36, 100) for r in rows)
    for r in (*rows, *GRIDS["tiny"]):
        cfg = load_config(None, [], None, defaults=row_config(r, cycles=7, seed=3))
        assert (cfg.sensors.count, cfg.robots.count) == (r.sensors, r.robots)
        assert cfg.limits.max_cycles == 7 and cfg.seed == 3


def _row(env: str, m: int, n: int, p50: float) -> dict:
    return {
        "env": env,
        "sensors": m,
        "robots": n,
        "processes": m + n + 2,
        "cycles": 12,
        "startup_s": 3.0,
        "planning_p50_ms": p50,
        "planning_p95_ms": 2 * p50,
        "messages_per_s": 5000,
        "bytes_per_cycle": 10**6,
        "pss_mib": 2000,
        "error": "",
    }


def test_the_plot_and_table_show_rows_seed_and_floor() -> None:
    rows = [
        _row("dense-grid", 25, 25, 300.0),
        _row("dense-grid", 25, 100, 850.0),
        _row("dense-grid", 64, 100, 1200.0),
        _row("sparse-random", 36, 100, 500.0),
        {"env": "dense-grid", "sensors": 64, "robots": 250, "error": "RunFailed: x"},
    ]
    svg = plot(rows, 0.12)
    assert svg.count("<polyline") == 2  # robots at 25 sensors, sensors at 100 robots
    assert "seed dense-grid 25/100: 2.07 s" in svg and "seed sparse-random 36/100" in svg
    assert "network floor: one hop 0.12 ms" in svg and "sparse random 36/100" in svg
    assert "dense grid 64/250" not in svg  # the failed row is not drawn
    ok = plot([*rows[:-1], _row("dense-grid", 64, 250, 2000.0)], 0.12)
    assert "dense grid 64/250: 2000" in ok  # on neither line: a mark of its own
    md = markdown(rows, floor_ms=0.12, cycles=12)
    assert "| dense-grid | 25 | 100 | 127 | 12 | 3.0 | 850.0 |" in md
    assert "RunFailed: x" in md
    assert "failed" in line(rows[-1]) and "planning p50 850.0 ms" in line(rows[1])
