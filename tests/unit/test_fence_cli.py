"""``netguide fop``: exit codes, JSON fields (interfaces.md), plots, bad input."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from netguide.launch.cli.main import main

DATA = Path(__file__).parents[1] / "data" / "fence"
BASE = ["--length", "5.4", "--robots", "3", "--velocity", "0.1", "--turn", "6", "--samples", "6"]


def run_json(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def test_predict_json_fields(capsys):
    out = run_json(capsys, ["fop", "predict", *BASE, "--overlap", "2", "--delay", "linear:0.5",
                            "--points", "0.45,2.25,2.55,2.85", "--json"])  # fmt: skip
    assert set(out) >= {"model", "points", "fence"}
    assert [p["at"] for p in out["points"]] == [0.45, 2.25, 2.55, 2.85]
    for p in out["points"]:
        assert set(p) >= {"at", "intervals", "avg", "max"}
        assert p["avg"] == pytest.approx(sum(p["intervals"]) / len(p["intervals"]))
        assert p["max"] == max(p["intervals"])
    assert set(out["fence"]) >= {"avg_interval", "max_interval", "std_interval", "std_frequency"}
    assert out["model"]["method"] == "simulation"
    assert set(out["old_model"]["fence"]) >= {"avg_interval", "std_interval"}


def test_predict_closed_form_agrees_with_exact_for_linear_d(capsys):
    argv = ["fop", "predict", *BASE, "--overlap", "3", "--delay", "linear:0.5", "--json",
            "--points", "0.1,1.0,2.0,3.3,5.3"]  # fmt: skip
    exact = run_json(capsys, argv)
    closed = run_json(capsys, [*argv, "--closed-form"])
    assert closed["model"]["method"] == "closed-form"
    for a, b in zip(exact["points"], closed["points"], strict=True):
        assert a["intervals"] == pytest.approx(b["intervals"], abs=1e-9)
    for key in ("avg_interval", "max_interval", "std_interval", "std_frequency"):
        assert exact["fence"][key] == pytest.approx(closed["fence"][key], abs=1e-9)


def test_optimize_json_fields_and_plot(capsys, tmp_path):
    plot = tmp_path / "intervals.svg"
    out = run_json(capsys, ["fop", "optimize", *BASE, "--delay", "quadratic:0.2", "--json",
                            "--plot", str(plot)])  # fmt: skip
    assert set(out["by_criterion"]) >= {"avg", "min_frequency", "uniformity"}
    assert out["by_criterion"]["uniformity"] == 1
    assert [row["overlap"] for row in out["table"]] == [1, 2, 3]
    for row in out["table"]:
        assert set(row) >= {
            "overlap",
            "avg_interval",
            "max_interval",
            "std_interval",
            "std_frequency",
        }
    assert set(out["old_model"]["by_criterion"]) >= {"avg", "min_frequency", "uniformity"}
    svg = plot.read_text()
    assert svg.startswith("<svg") and svg.count("o = ") == 3 and "<circle" in svg


def test_predict_plot_and_text(capsys, tmp_path):
    plot = tmp_path / "p.svg"
    assert main(["fop", "predict", *BASE, "--overlap", "1", "--plot", str(plot)]) == 0
    assert "period" in capsys.readouterr().out
    assert plot.read_text().rstrip().endswith("</svg>")


def test_table_delay_from_csv(capsys, tmp_path):
    table = tmp_path / "d.csv"
    shutil.copy(DATA / "concave-delay.csv", table)
    out = run_json(capsys, ["fop", "predict", *BASE, "--overlap", "2", "--delay", f"table:{table}",
                            "--json"])  # fmt: skip
    assert out["model"]["delay"].startswith("table")


def test_inverse_json(capsys):
    out = run_json(capsys, ["fop", "inverse", *BASE, "--overlap", "2", "--delay", "none",
                            "--max-robots", "4", "--turn-range", "0:40", "--turn-steps", "4",
                            "--json"])  # fmt: skip
    for label in ("new", "old_model"):
        assert set(out[label]) == {"robots", "turn"}
        assert set(out[label]["robots"]["best_by_robots"]) == {"2", "3", "4"}
    avg = [c for c in out["new"]["turn"]["changes"] if c["criterion"] == "avg"]
    assert avg and avg[0]["turn"] == pytest.approx(18.0, abs=1e-2)


def test_experiment_default_config(capsys):
    out = run_json(capsys, ["fop", "experiment", "--json", "--seed", "2"])
    assert [o["overlap"] for o in out["overlaps"]] == [1, 2]
    assert out["model"]["length"] == 5.4 and out["model"]["robots"] == 3
    first = out["overlaps"][0]
    assert [round(p["at"], 2) for p in first["points"]] == [0.45, 2.25, 2.55, 2.85]
    assert set(first["points"][0]["error"]) == {"old", "new", "closed_form"}
    assert set(first["segments"][0]) >= {"segment", "old", "new", "observed"}


def test_experiment_config_file_with_csv_delay(capsys, tmp_path):
    shutil.copy(DATA / "concave-delay.csv", tmp_path / "d.csv")
    cfg = tmp_path / "exp.yaml"
    cfg.write_text(
        "length: 4.0\nrobots: 2\nvelocity: 0.2\nturn: 3\ndelay: table:d.csv\n"
        "points: [1.0, 3.0]\noverlaps: [1, 2]\nruns: {1: 2, 2: 2}\nsamples_per_segment: 4\n"
    )
    assert main(["fop", "experiment", str(cfg)]) == 0
    assert "Figure 5" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["fop", "predict", *BASE, "--overlap", "4"], "--overlap"),
        (["fop", "predict", *BASE, "--overlap", "x"], "--overlap"),
        (["fop", "predict", *BASE, "--overlap", "1", "--delay", "cubic:1"], "--delay"),
        (["fop", "predict", *BASE, "--overlap", "1", "--delay", "linear:-1"], "--delay"),
        (
            ["fop", "predict", *BASE, "--overlap", "1", "--delay", "table:/nonexistent.csv"],
            "--delay",
        ),
        (["fop", "predict", *BASE, "--overlap", "1", "--points", "9"], "--points"),
        (["fop", "optimize", "--length", "5.4", "--robots", "-1", *BASE[4:]], "--robots"),
        (["fop", "inverse", *BASE, "--overlap", "1", "--turn-range", "5"], "--turn-range"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(capsys, argv, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err and "Traceback" not in err


def test_bad_table_and_config_name_the_file(capsys, tmp_path):
    table = tmp_path / "bad.csv"
    table.write_text("distance,seconds\n1,2\n2,1\n")
    assert main(["fop", "predict", *BASE, "--overlap", "1", "--delay", f"table:{table}"]) == 2
    assert "bad.csv" in capsys.readouterr().err
    cfg = tmp_path / "bad.yaml"
    cfg.write_text("length: 5\nrobots: 3\nvelocity: 0.1\nturn: 6\npoints: []\noverlaps: [1]\n"
                   "runs: {1: 1}\ncolour: red\n")  # fmt: skip
    assert main(["fop", "experiment", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert "bad.yaml" in err and "colour" in err and err.count("\n") == 1


def test_missing_required_option_exits_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["fop", "predict", "--length", "5"])
    assert exc.value.code == 2
