"""The tables of a run's page (interfaces.md "Run directory"; docs/interfaces.md "Report pages"):
headline figures, key / value tables, lists of records as grid tables and the per-phase table
of ``summary.json``. Pure functions from values to HTML."""

from __future__ import annotations

from collections.abc import Collection, Mapping, Sequence
from typing import Any

from netguide.launch.output.plots import esc, fmt

#: summary keys that hold one figure per phase; they go into the per-phase table
PHASE_KEYS = ("phase_ms", "messages", "bytes")
#: a list of records with more rows than this is cut (the rest counted)
MAX_ROWS = 60


def headline(summary: Mapping[str, Any], keys: Sequence[str]) -> str:
    cells = [
        f"<div><b>{esc(fmt(summary[k]))}</b><span>{esc(k)}</span></div>"
        for k in keys
        if k in summary and not isinstance(summary[k], Mapping | list)
    ]
    return f"<div id='headline'>{''.join(cells)}</div>" if cells else ""


def kv_table(items: Mapping[str, Any]) -> str:
    rows = "".join(f"<tr><th>{esc(k)}</th><td>{esc(fmt(v))}</td></tr>" for k, v in items.items())
    return f"<table class='kv'>{rows}</table>"


def _flat(record: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """One level of nesting spread into ``outer inner`` columns; deeper values formatted."""
    out: dict[str, Any] = {}
    for k, v in record.items():
        if isinstance(v, Mapping) and not prefix:
            out.update(_flat(v, f"{k} "))
        else:
            out[f"{prefix}{k}"] = v
    return out


def records_table(records: Sequence[Mapping[str, Any]], *, table_id: str = "") -> str:
    """A list of records as one grid table (columns: the union of their keys, in order)."""
    flat = [_flat(r) for r in records if isinstance(r, Mapping)]
    if not flat:
        return "<p>none</p>"
    cols: list[str] = []
    for r in flat:
        cols += [k for k in r if k not in cols]
    head = "".join(f"<th>{esc(c)}</th>" for c in cols)
    body = "".join(
        "<tr>" + "".join(f"<td>{esc(fmt(r.get(c)))}</td>" for c in cols) + "</tr>"
        for r in flat[:MAX_ROWS]
    )
    more = f"<p class='hint'>{len(flat) - MAX_ROWS} more rows</p>" if len(flat) > MAX_ROWS else ""
    ident = f" id='{esc(table_id)}'" if table_id else ""
    return (
        f"<div class='scroll'><table class='grid'{ident}><thead><tr>{head}</tr></thead>"
        f"<tbody>{body}</tbody></table></div>{more}"
    )


def summary_html(summary: Mapping[str, Any], *, skip: Collection[str] = ()) -> str:
    """``summary.json``: plain figures as a key / value table, lists of records and mappings of
    mappings as grid tables, the per-phase figures as one table; ``skip``: keys shown elsewhere."""
    if not summary:
        return "<section id='summary'><h2>Summary</h2><p>no summary.json</p></section>"
    plain: dict[str, Any] = {}
    grids: list[str] = []
    for k, v in summary.items():
        if k in skip or (k in PHASE_KEYS and isinstance(v, Mapping)):
            continue
        if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v):
            grids.append(f"<h3>{esc(k)}</h3>" + records_table(v))
        elif isinstance(v, Mapping) and v and all(isinstance(x, Mapping) for x in v.values()):
            rows = [{"": name, **x} for name, x in v.items()]
            grids.append(f"<h3>{esc(k)}</h3>" + records_table(rows))
        else:
            plain[k] = v
    out = ["<section id='summary'><h2>Summary</h2>", kv_table(plain), *grids]
    out.append(_phase_table(summary))
    out.append("</section>")
    return "".join(out)


def _phase_table(summary: Mapping[str, Any]) -> str:
    tables = {k: summary[k] for k in PHASE_KEYS if isinstance(summary.get(k), Mapping)}
    if not tables:
        return ""
    phases: list[str] = []
    for t in tables.values():
        phases += [str(p) for p in t if str(p) not in phases]
    cols: list[tuple[str, str, str | None]] = []  # (heading, table, sub key)
    for key, t in tables.items():
        subs: list[str] = []
        for v in t.values():
            if isinstance(v, Mapping):
                subs += [str(s) for s in v if str(s) not in subs]
        label = "ms" if key == "phase_ms" else key
        cols += [(f"{label} {s}", key, s) for s in subs] if subs else [(label, key, None)]
    head = "".join(f"<th>{esc(h)}</th>" for h, _, _ in cols)
    body = []
    for p in phases:
        cells = []
        for _, key, sub in cols:
            v = tables[key].get(p)
            if sub is not None:
                v = v.get(sub) if isinstance(v, Mapping) else None
            cells.append(f"<td>{esc(fmt(v))}</td>")
        body.append(f"<tr><th>{esc(p)}</th>{''.join(cells)}</tr>")
    return (
        f"<h3>Per phase</h3><table class='grid'><thead><tr><th>phase</th>{head}</tr></thead>"
        f"<tbody>{''.join(body)}</tbody></table>"
    )
