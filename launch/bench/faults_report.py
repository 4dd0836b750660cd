"""The tables and the loss curve of ``netguide bench faults`` (bench.md "netguide bench
faults"): one table per deployment and mode, one line per cell, means over seeds."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from typing import Any

from netguide.launch.bench.matrix import LOSS
from netguide.launch.output.charts import Chart, line_svg


def _mean(xs: Iterable[float | None]) -> float:
    v = [x for x in xs if x is not None]
    return sum(v) / len(v) if v else float("nan")


def _groups(rows: list[dict[str, Any]]) -> list[tuple[str, str]]:
    return list(dict.fromkeys((r["deployment"], r["mode"]) for r in rows))


def _causes(rs: list[dict[str, Any]]) -> str:
    total: Counter[str] = Counter()
    for r in rs:
        for item in (r["dropped_by_cause"] or "").split():
            k, _, v = item.partition("=")
            total[k] += int(v)
    return " ".join(f"{k}={v / len(rs):.0f}" for k, v in sorted(total.items()))


def _arrived(ok: list[dict[str, Any]]) -> str:
    mean = _mean(r["arrived"] for r in ok)
    return f"{mean:.1f} / {ok[0]['robots']}" if mean == mean else f"- / {ok[0]['robots']}"


def _line(cell: str, rs: list[dict[str, Any]]) -> str:
    ok = [r for r in rs if r["status"] == "ok"]
    if not ok:
        r = rs[0]
        return f"| {cell} | {len(rs)} | {r['status']}: {r['error']} |" + " |" * 11
    reasons = sorted({r["stuck_reason"] for r in ok if r["stuck"] and r["stuck_reason"]})
    stuck = sum(1 for r in ok if r["stuck"])
    lost = [r["lost"] for r in ok if r["lost"] is not None]
    adopt = "; ".join(r["adoption_cycles"] for r in ok if r["adoption_cycles"])
    patrol = "; ".join(dict.fromkeys(r["patrol"] for r in ok if r["patrol"]))
    bad = "" if len(ok) == len(rs) else f" ({len(rs) - len(ok)} {rs[-1]['status']})"
    return (
        f"| {cell} | {len(ok)}{bad} | {_arrived(ok)} "
        f"| {stuck}{' (' + '; '.join(reasons) + ')' if reasons else ''} "
        f"| {sum(lost) if lost else ''} | {_mean(r['cycles'] for r in ok):.1f} "
        f"| {_mean(r['cycles_ratio'] for r in ok):.2f} "
        f"| {sum(r['collisions'] or 0 for r in ok)} | {sum(r['illegal'] or 0 for r in ok)} "
        f"| {_causes(ok)} | {adopt} | {_mean(r['wall_s'] for r in ok):.0f} "
        f"| {sum(r['left_behind'] or 0 for r in ok)} | {patrol} |"
    )


def markdown(rows: list[dict[str, Any]]) -> str:
    lines = ["# `netguide bench faults`", ""]
    for dep, mode in _groups(rows):
        mine = [r for r in rows if r["deployment"] == dep and r["mode"] == mode]
        lines += [
            f"## {dep}, {mode}",
            "",
            "| faults | runs | arrived (mean) | stuck runs (reasons) | lost robots | cycles "
            "(mean) | cycles / fault-free | collisions | illegal | dropped by cause (mean) "
            "| death to adoption (cycles) | wall s (mean) | left behind | patrol |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        for cell in dict.fromkeys(r["cell"] for r in mine):
            lines.append(_line(cell, [r for r in mine if r["cell"] == cell]))
        lines.append("")
    curve = loss_curve(rows)
    if curve:
        lines += ["## Cycles to finish against loss on every link", ""]
        lines.append("| loss | " + " | ".join(curve) + " |")
        lines.append("|---|" + "---|" * len(curve))
        for i, p in enumerate((0.0, *LOSS)):
            vals = [curve[k][i] for k in curve]
            lines.append(f"| {p:.0%} | " + " | ".join(f"{v:.1f}" for v in vals) + " |")
    return "\n".join(lines) + "\n"


def loss_curve(rows: list[dict[str, Any]]) -> dict[str, list[float]]:
    """Navigation's cycles to finish (mean over seeds) at 0 % and each loss rate on every
    link, by ``deployment mode``; groups without a loss cell are left out."""
    out = {}
    for dep, mode in _groups(rows):
        mine = [
            r for r in rows if r["deployment"] == dep and r["mode"] == mode and r["status"] == "ok"
        ]
        if not any(r["cell"].startswith("loss") for r in mine) or mine[0]["arrived"] is None:
            continue
        out[f"{dep} {mode}"] = [
            _mean(r["cycles"] for r in mine if r["cell"] == ("none" if p == 0 else f"loss {p:.0%}"))
            for p in (0.0, *LOSS)
        ]
    return out


def loss_svg(rows: list[dict[str, Any]]) -> str:
    """Cycles to finish (mean over seeds) against the loss rate, one line per deployment and
    mode."""
    rates = (0.0, *LOSS)
    series = {
        name: [(p, v) for p, v in zip(rates, vs, strict=True) if v == v]
        for name, vs in loss_curve(rows).items()
    }
    chart = Chart(
        series,
        x_label="loss on every link",
        y_label="cycles to finish",
        x_ticks=[(p, f"{p:.0%}") for p in rates],
    )
    return line_svg(chart)
