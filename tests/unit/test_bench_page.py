"""The bench pages (docs/bench.md, "Bench pages"): from a stubbed set of bench rows, the
bench's own ``bench.md`` writer and the shared page writer; the page's tables hold the cells
of ``bench.md``'s tables, its plots hold the means of the rows and the seed's and anchors'
figures, its header says what ran, and it loads nothing from the network."""

from __future__ import annotations

import html.parser
import json
import re
from pathlib import Path
from typing import Any

import pytest

from netguide.launch.bench.navigate import Options, write_outputs
from netguide.launch.bench.oneshot import write_oneshot
from netguide.launch.bench.plots import navigate_plots, oneshot_plots
from netguide.launch.cli.main import main
from netguide.launch.output.bench_page import BenchHead, md_html, write_bench_page


class _Page(html.parser.HTMLParser):
    """The tables (rows of cell texts), the tooltips of the plots and every URL attribute."""

    def __init__(self) -> None:
        super().__init__()
        self.tables: list[list[list[str]]] = []
        self.titles: list[str] = []
        self.urls: list[str] = []
        self._cell: list[str] | None = None
        self._title: list[str] | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.urls += [v or "" for k, v in attrs if k in ("src", "href", "xlink:href")]
        if tag == "table":
            self.tables.append([])
        elif tag == "tr":
            self.tables[-1].append([])
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "title":
            self._title = []

    def handle_endtag(self, tag: str) -> None:
        if tag in ("td", "th") and self._cell is not None:
            self.tables[-1][-1].append("".join(self._cell).strip())
            self._cell = None
        elif tag == "title" and self._title is not None:
            self.titles.append("".join(self._title))
            self._title = None

    def handle_data(self, data: str) -> None:
        if self._cell is not None:
            self._cell.append(data)
        if self._title is not None:
            self._title.append(data)


def parse(page: Path) -> _Page:
    p = _Page()
    p.feed(page.read_text())
    return p


def md_tables(text: str) -> list[list[list[str]]]:
    """The tables of a Markdown text, cells stripped of their code marks, separators dropped."""
    tables: list[list[list[str]]] = []
    prev = False
    for line in text.splitlines():
        is_row = line.startswith("|")
        if is_row and not re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", line.strip()):
            if not prev:
                tables.append([])
            tables[-1].append([c.strip().replace("`", "") for c in line.strip()[1:-1].split("|")])
        prev = is_row
    return tables


def paper_rows() -> list[dict[str, Any]]:
    rows = []
    for n, ratios in ((25, (1.1, 1.3)), (75, (1.2, 1.26))):
        for seed, ratio in enumerate(ratios, start=1):
            rows.append(
                {
                    "suite": "paper",
                    "group": "dense-grid",
                    "env": "dense-grid",
                    "sensors": 25,
                    "robots": n,
                    "penalty": True,
                    "seed": seed,
                    "solved": True,
                    "stuck": False,
                    "arrived": n,
                    "cycles": 30 + n // 5 + seed,
                    "makespan": 29 + n // 5 + seed,
                    "makespan_lb": 20,
                    "path_ratio": ratio,
                    "soc_over_lb": ratio,
                    "moves_over_lb": ratio,
                    "deadlocks": seed - 1,
                    "enforcements": 3,
                    "collisions": 0,
                    "planning_p50_ms": 100.0 + seed,
                    "planning_p95_ms": 300.0,
                    "wall_s": 5.0,
                }
            )
    return rows


def test_a_navigate_page_holds_the_tables_and_the_means(tmp_path: Path) -> None:
    rows = paper_rows()
    write_outputs(tmp_path, "paper", rows, opt=Options(seeds=2, jobs=1), wall=3.0)
    head = BenchHead(suite="navigate --suite paper", command="netguide bench x", seeds="2 seeds")
    page = write_bench_page(tmp_path, head, navigate_plots(rows))
    got = parse(page)
    want = md_tables((tmp_path / "bench.md").read_text())
    assert want and got.tables == want
    # the plots: our mean path ratio per robot count, the seed's Table II figure at 75
    assert "ours, 25 sensors, penalty on: 25, 1.2" in got.titles
    assert "ours, 25 sensors, penalty on: 75, 1.23" in got.titles
    assert "seed 25/75 penalty on: 75, 1.24" in got.titles
    assert "ours, 25 sensors, penalty on: 75, 45.5" in got.titles  # mean solution steps
    assert got.urls == []
    text = page.read_text()
    assert "<script src" not in text and "url(" not in text and "@import" not in text


def test_a_oneshot_page_has_the_anchors_bars(tmp_path: Path) -> None:
    rows = [
        {"setting": "dense8", "instance": i, "robots": 75, "solved": i != 2, "home": 75,
         "home_max": 75, "makespan": 25 if i != 2 else None, "makespan_lb": 18,
         "soc": 100, "lb": 80, "soc_over_lb": 1.25 if i != 2 else None, "moves_over_lb": 1.1,
         "mean_cost_ratio": 1.3, "cycles": 25, "collisions": 0, "wall_s": 2.0}
        for i in range(4)
    ]  # fmt: skip
    write_oneshot(tmp_path, rows, opt=Options(jobs=1), wall=1.0)
    head = BenchHead(suite="navigate --suite oneshot", command="c", seeds="1 seed")
    got = parse(write_bench_page(tmp_path, head, oneshot_plots(rows)))
    assert got.tables == md_tables((tmp_path / "bench.md").read_text())
    assert "dense8 ours: 0.75" in got.titles  # 3 of 4 solved
    assert "dense8 PIBT: 0.92" in got.titles  # 23 of 25 (ANCHORS.md)
    assert "dense8 ours: 1.25" in got.titles


def test_the_header_is_the_runs_own(tmp_path: Path) -> None:
    (tmp_path / "loss.svg").write_text("<?xml version='1.0'?>\n<svg id='own'><circle/></svg>\n")
    head = BenchHead(suite="faults", command="netguide bench faults --seeds 2", seeds="2 seeds")
    text = write_bench_page(tmp_path, head).read_text()
    assert "<svg id='own'>" in text and "<?xml" not in text
    for shown in ("faults", "netguide bench faults --seeds 2", "2 seeds", "cores", head.date):
        assert shown in text
    assert "no bench.md" in text


def test_markdown_subset() -> None:
    out = md_html(
        "# T\n\nsome `code` <b>\nmore\n\n- one\n- two\n\n    pre <x>\n\n| a |\n|---|\n| 1 |"
    )
    assert out.startswith("<h2>T</h2><p>some <code>code</code> &lt;b&gt; more</p>")
    assert "<ul><li>one</li><li>two</li></ul>" in out
    assert "<pre>pre &lt;x&gt;</pre>" in out
    assert "<thead><tr><th>a</th></tr></thead><tbody><tr><td>1</td></tr></tbody>" in out


def test_the_bench_command_writes_the_page_and_names_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import netguide.launch.bench.navigate as nav

    def fake(suite: str, out: Path, opt: Options, progress: bool = True) -> list[dict[str, Any]]:
        rows = paper_rows()
        write_outputs(out, suite, rows, opt=opt, wall=1.0)
        return rows

    monkeypatch.setattr(nav, "navigate", fake)
    out = tmp_path / "b"
    assert main(["bench", "navigate", "--suite", "paper", "--out", str(out), "-q"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[-1] == f"page: {out / 'bench.html'}"
    text = (out / "bench.html").read_text()
    assert f"netguide bench navigate --suite paper --out {out} -q" in text
    assert "2 seeds (1, 2) in 2 cells" in text
    assert json.loads(json.dumps(parse(out / "bench.html").tables)) == md_tables(
        (out / "bench.md").read_text()
    )


def test_schedules_and_probes_get_a_page_of_their_figures(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import netguide.launch.bench.runtime as rt
    import netguide.launch.bench.schedules as sch

    res = {"schedules": 3, "seed": 4, "collisions": 0, "illegal_moves": 0, "arrived_fraction": 0.97}
    monkeypatch.setattr(sch, "bench_schedules", lambda n, **kw: {**res, "schedules": n})
    monkeypatch.setattr(rt, "measure", lambda n: {"children": n, "ready_s": 0.5 * n})
    out = tmp_path / "s"
    assert main(["bench", "faults", "--schedules", "3", "--seeds", "4", "--out", str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"page: {out / 'bench.html'}"
    got = parse(out / "bench.html")
    assert ["arrived_fraction", "0.97"] in got.tables[0]
    assert "3 random schedules drawn from seed 4" in (out / "bench.html").read_text()
    out = tmp_path / "r"
    assert main(["bench", "runtime", "--children", "2", "4", "--out", str(out)]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"page: {out / 'bench.html'}"
    assert parse(out / "bench.html").tables == [
        [["children", "ready_s"], ["2", "1.0"], ["4", "2.0"]]
    ]
