"""``bench.html`` of a bench folder (docs/bench.md, "Bench pages"): one self-contained page
per ``netguide bench ...``, written beside ``bench.md`` by every bench.

The page has an honest header (the suite, the seeds each cell ran, the command as typed, the
date and the machine, with its load at the time), the bench's plots (SVG drawn by
:func:`netguide.launch.output.charts.line_svg` and ``bars_svg``: ours beside the seed's and the
anchor solvers' figures where the bench has them, and every ``*.svg`` the bench wrote into its
folder) and every table of ``bench.md``, converted from its Markdown. The styling is the run
pages' CSS (``assets/report.css``); nothing is loaded from the network. A short inline script
writes what the browser drew into ``#drawn`` (charts, points with a size on screen, tables)
for the browser test.

:func:`render_bench_page` is a pure function of the header, the Markdown and the plots;
:func:`write_bench_page` reads the folder and writes the page.
"""

from __future__ import annotations

import datetime as _dt
import json
import os
import platform
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from netguide.launch.output.plots import esc

PAGE = "bench.html"

#: the bench page's own rules, after the run pages' CSS
_BENCH_CSS = (
    ".charts{display:flex;flex-wrap:wrap;gap:12px}.charts svg{max-width:100%;height:auto;"
    "background:#fff}.charts .chart{width:480px}code{background:#eef0f3;padding:0 3px;"
    "border-radius:3px}table.grid td:first-child{text-align:left}"
    "dl.head{display:grid;grid-template-columns:max-content 1fr;gap:2px 14px;margin:4px 0}"
    "dl.head dt{color:#555}dl.head dd{margin:0}"
)

#: the drawn state, for a reader of the DOM (the browser test)
_JS = (
    "(function(){var c=document.querySelectorAll('#plots svg'),n=0,p=[];"
    "c.forEach(function(s){s.querySelectorAll('circle,rect').forEach(function(e){"
    "var b=e.getBBox();if(e.querySelector('title')&&b.width>0&&b.height>0){n++;"
    "p.push(e.textContent);}});});"
    "document.getElementById('drawn').textContent=JSON.stringify({charts:c.length,"
    "points:n,titles:p,tables:document.querySelectorAll('#tables table').length});})();"
)


def _machine() -> str:
    """Cores, CPU model, memory, OS and Python of this machine, and its load now."""
    model = ""
    mem = ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = " " + line.split(":", 1)[1].strip()
                break
        kb = next(
            int(ln.split()[1])
            for ln in Path("/proc/meminfo").read_text().splitlines()
            if ln.startswith("MemTotal")
        )
        mem = f", {kb / 2**20:.1f} GiB"
    except (OSError, StopIteration, ValueError, IndexError):
        pass
    try:
        load = f", load average {os.getloadavg()[0]:.1f} (1 min) when written"
    except OSError:
        load = ""
    return (
        f"{os.cpu_count()} cores{model}{mem}, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}{load}"
    )


@dataclass
class BenchHead:
    """The header of a bench page: what ran, how many seeds each cell ran, and where."""

    suite: str
    command: str
    seeds: str
    date: str = field(
        default_factory=lambda: _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    )
    machine: str = field(default_factory=_machine)
    notes: Sequence[tuple[str, str]] = ()


# ---------------------------------------------------------------- Markdown, the bench's subset

_CODE = re.compile(r"`([^`]+)`")
_BOLD = re.compile(r"\*\*([^*]+)\*\*")
_ITALIC = re.compile(r"(?<![\w*])\*([^*\s][^*]*)\*(?![\w*])")


def _inline(text: str) -> str:
    """Escaped text with ``code``, **bold** and *italic* spans."""
    out = _CODE.sub(lambda m: f"<code>{m.group(1)}</code>", esc(text))
    out = _BOLD.sub(r"<b>\1</b>", out)
    return _ITALIC.sub(r"<i>\1</i>", out)


def table_cells(line: str) -> list[str]:
    """The cells of one Markdown table line (``| a | b |``)."""
    body = line.strip()
    body = body[1:] if body.startswith("|") else body
    body = body[:-1] if body.endswith("|") else body
    return [c.strip() for c in body.split("|")]


def _table(lines: Sequence[str]) -> str:
    rows = [table_cells(ln) for ln in lines]
    if len(rows) > 1 and all(re.fullmatch(r":?-*:?", c) for c in rows[1]):
        head, body = rows[0], rows[2:]
    else:
        head, body = [], rows
    width = max(len(r) for r in rows)
    th = "".join(f"<th>{_inline(c)}</th>" for c in head)
    trs = "".join(
        "<tr>" + "".join(f"<td>{_inline(c)}</td>" for c in r + [""] * (width - len(r))) + "</tr>"
        for r in body
    )
    thead = f"<thead><tr>{th}</tr></thead>" if head else ""
    return f"<div class='scroll'><table class='grid'>{thead}<tbody>{trs}</tbody></table></div>"


def md_html(text: str) -> str:
    """The Markdown of ``bench.md`` as HTML: headings (one level down, the page has its own
    title), tables, lists, indented code and paragraphs."""
    out: list[str] = []
    block: list[str] = []
    kind = ""

    def flush() -> None:
        nonlocal kind
        if kind == "table":
            out.append(_table(block))
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{_inline(x)}</li>" for x in block) + "</ul>")
        elif kind == "pre":
            out.append("<pre>" + esc("\n".join(block)) + "</pre>")
        elif kind == "p":
            out.append(f"<p>{_inline(' '.join(block))}</p>")
        block.clear()
        kind = ""

    for raw in text.splitlines():
        line = raw.rstrip()
        now = (
            "table"
            if line.lstrip().startswith("|")
            else "list"
            if line.startswith("- ")
            else "pre"
            if line.startswith("    ") and kind in ("", "pre")
            else "p"
            if line.strip()
            else ""
        )
        heading = re.match(r"(#{1,5}) (.*)", line)
        if heading or now != kind:
            flush()
        if heading:
            level = min(len(heading.group(1)) + 1, 6)
            out.append(f"<h{level}>{_inline(heading.group(2))}</h{level}>")
            continue
        kind = now
        if now == "list":
            block.append(line[2:])
        elif now == "pre":
            block.append(line[4:])
        elif now:
            block.append(line)
    flush()
    return "".join(out)


def _md_cell(v: object) -> str:
    text = v if isinstance(v, str) else json.dumps(v, default=str)
    return text.replace("|", "/").replace("\n", " ")


def kv_markdown(title: str, items: Mapping[str, Any]) -> str:
    """A bench result of one record as a ``bench.md``: a heading and a two-column table."""
    rows = [f"| {k} | {_md_cell(v)} |" for k, v in items.items()]
    return "\n".join([f"# {title}", "", "| figure | value |", "|---|---|", *rows]) + "\n"


def records_markdown(title: str, records: Sequence[Mapping[str, Any]]) -> str:
    """Records as a ``bench.md`` section: a heading and one table (the union of the keys)."""
    cols: list[str] = []
    for r in records:
        cols += [k for k in r if k not in cols]
    rows = ["| " + " | ".join(_md_cell(r.get(c, "")) for c in cols) + " |" for r in records]
    head = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)] if cols else []
    return "\n".join([f"## {title}", "", *head, *rows]) + "\n"


# ---------------------------------------------------------------- the page


def render_bench_page(head: BenchHead, markdown: str, plots: Sequence[str]) -> str:
    """The page: header, plots, the tables of ``markdown`` (see the module docstring)."""
    css = resources.files("netguide.launch.output").joinpath("assets", "report.css")
    facts = [
        ("suite", head.suite),
        ("seeds per cell", head.seeds),
        ("command", head.command),
        ("date", head.date),
        ("machine", head.machine),
        *head.notes,
    ]
    dl = "".join(
        f"<dt>{esc(k)}</dt><dd>{f'<code>{esc(v)}</code>' if k == 'command' else esc(v)}</dd>"
        for k, v in facts
    )
    charts = "".join(f"<div>{svg}</div>" for svg in plots if svg)
    parts = [
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>",
        "<meta name='viewport' content='width=device-width, initial-scale=1'>",
        f"<title>netguide bench {esc(head.suite)}</title>",
        f"<style>\n{css.read_text(encoding='utf-8')}{_BENCH_CSS}</style></head><body>",
        f"<header><h1>netguide bench <span>{esc(head.suite)}</span></h1></header><main>",
        f"<section id='head'><dl class='head'>{dl}</dl><p class='hint'>Timings depend on the "
        "machine and its load; path ratios, steps, solved counts and collisions do not (same "
        "config and seed, same run).</p></section>",
        f"<section id='plots'><h2>Plots</h2><div class='charts'>{charts}</div></section>"
        if charts
        else "<section id='plots'><h2>Plots</h2><p>no plot for this bench</p></section>",
        f"<section id='tables'>{md_html(markdown) or '<p>no bench.md</p>'}</section>",
        "</main><pre id='drawn' hidden></pre>",
        f"<script>{_JS}</script></body></html>\n",
    ]
    return "".join(parts).encode("ascii", "xmlcharrefreplace").decode("ascii")


def _svg_only(text: str) -> str:
    """An SVG file's ``<svg>`` element (no XML prolog), to put inline."""
    start = text.find("<svg")
    return text[start:] if start >= 0 else ""


def write_bench_page(out: Path, head: BenchHead, plots: Sequence[str] = ()) -> Path:
    """Write ``out/bench.html`` from ``out/bench.md``, ``plots`` and the folder's ``*.svg``
    files; return its path."""
    md = out / "bench.md"
    markdown = md.read_text(encoding="utf-8") if md.is_file() else ""
    files = [_svg_only(p.read_text(encoding="utf-8")) for p in sorted(out.glob("*.svg"))]
    page = out / PAGE
    out.mkdir(parents=True, exist_ok=True)
    page.write_text(render_bench_page(head, markdown, [*plots, *files]), encoding="ascii")
    return page
