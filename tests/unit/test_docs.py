"""Every document a docstring or comment cites exists in ``docs/`` with the section it names.

Forms read in the sources (whitespace, line breaks and ``#`` comment markers collapse to one
space first):

* ``navigate.md "One planning cycle"``, ``runtime.md, "Keys"``, ``docs/area-patrol.md, "In the
  runtime"``, ``spec/fence-patrol.md`` ``("Setting", "Motion model")``: a section; the doc must
  have a heading with that title (a trailing parenthesis in the heading, such as
  ``(`netguide run`)``, and backticks are ignored);
* ``runtime.md: "A node drops ..."``, and any quoted string of more than five words: a
  quotation; the doc's text must contain it (backticks ignored);
* ``navigate.md step 3``, ``steps 1 and 9``, ``steps 1-9``: the doc has a ``Step N. <title>``
  heading for each step named (``<title>`` alone also counts as a section title);
* a bare ``interfaces.md``: the file exists.

``spec/`` and ``docs/`` prefixes both resolve to ``docs/``; a path below them
(``docs/notes/fence.md``) to that file in ``docs/``. Design notes under ``docs/notes/`` are
merged into the documents: a section cited in a notes file that is gone must be a heading of
one of ``docs/*.md``. Files named ``.md`` that are not
documents of this repository (outputs the code writes, data notes outside it) are listed in
:data:`NOT_DOCS`.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
SCANNED = ("runtime", "nodes", "robots", "patrol", "launch")

#: ``.md`` names in the sources that are not documents in ``docs/``
NOT_DOCS = {
    "bench": "an output file of netguide bench navigate",
    "ANCHORS": "the notes of the benchmark data folder (shared/data), read at run time",
    "CONVENTIONS": "the project's coding conventions, kept beside the repository",
}

_NAME = r"(?<![\w./-])(?:(?:docs|spec)/)?(?P<name>(?:[\w-]+/)*[A-Za-z][\w-]*)\.md"
_QUOTE = r'"(?P<sec>[^"]{1,200})"'
#: ``name.md "Section"``, ``name.md, "Section"``, ``name.md: "quote"``, ``name.md`` ``("A", "B")``
CITE = re.compile(_NAME + r"(?:``)?(?P<sep>(?=[\s,:(])\s*[,:]?\s*\(?\s*)" + _QUOTE)
#: further quoted sections in the same parenthesis: ``("A", "B")``
MORE = re.compile(r'\s*[,;]\s*"(?P<sec>[^"]{1,200})"')
STEPS = re.compile(_NAME + r"(?:``)?\s+steps?\s+(?P<nums>\d+(?:\s*(?:-|and|,)\s*\d+)*)")
BARE = re.compile(_NAME)


def _flat(text: str) -> str:
    """The source text with every line break (and a following comment marker) as one space."""
    return re.sub(r"\s*\n\s*(?:#+\s*)?", " ", text)


def _norm(text: str) -> str:
    return re.sub(r"\s+", " ", text.replace("`", "")).strip()


def _headings(doc: Path) -> set[str]:
    out = set()
    for line in doc.read_text().splitlines():
        m = re.match(r"#{1,6}\s+(.*\S)", line)
        if m:
            title = _norm(m.group(1))
            out.add(title)
            out.add(re.sub(r"\s*\([^()]*\)\s*$", "", title))
            step = re.match(r"Step \d+\. (.*)", title)
            if step:
                out.add(step.group(1))
    return out


def _sources() -> list[Path]:
    return sorted(p for d in SCANNED for p in (ROOT / d).rglob("*.py"))


def citations() -> list[tuple[str, str, str, str]]:
    """``(source, doc name, kind, what)`` for every citation; kind: section, quote, step, file."""
    out: list[tuple[str, str, str, str]] = []
    for path in _sources():
        where = str(path.relative_to(ROOT))
        text = _flat(path.read_text())
        for m in CITE.finditer(text):
            name = m.group("name")
            quoted = [m.group("sec")]
            rest = text[m.end() :]
            while (more := MORE.match(rest)) is not None:
                quoted.append(more.group("sec"))
                rest = rest[more.end() :]
            for sec in quoted:
                quote = ":" in m.group("sep") or len(sec.split()) > 5
                out.append((where, name, "quote" if quote else "section", sec))
        for m in STEPS.finditer(text):
            nums = re.split(r"\s*(?:-|and|,)\s*", m.group("nums"))
            span = m.group("nums")
            if "-" in span and len(nums) == 2:
                nums = [str(k) for k in range(int(nums[0]), int(nums[1]) + 1)]
            out.extend((where, m.group("name"), "step", k) for k in nums)
        for m in BARE.finditer(text):
            out.append((where, m.group("name"), "file", ""))
    return out


CITED = citations()


def test_the_scan_finds_the_citations() -> None:
    kinds = {kind for _src, _name, kind, _what in CITED}
    assert {"section", "quote", "step", "file"} <= kinds
    assert any(name == "navigate" and kind == "section" for _s, name, kind, _w in CITED)


@pytest.mark.parametrize(
    ("source", "name", "kind", "what"),
    sorted(set(CITED)),
    ids=lambda v: str(v)[:40],
)
def test_citation_resolves(source: str, name: str, kind: str, what: str) -> None:
    if name.rsplit("/", 1)[-1] in NOT_DOCS:
        return
    doc = DOCS / f"{name}.md"
    if name.startswith("notes/") and not doc.is_file():
        # design notes merged into a document: the section is a heading of one of them
        if kind == "section":
            assert any(_norm(what) in _headings(d) for d in sorted(DOCS.glob("*.md"))), (
                f'{source} cites {name}.md "{what}": no such heading in docs/'
            )
        return
    assert doc.is_file(), f"{source} cites {name}.md: no docs/{name}.md"
    if kind == "section":
        assert _norm(what) in _headings(doc), (
            f'{source} cites {name}.md "{what}": no such heading in docs/{name}.md'
        )
    elif kind == "quote":
        assert _norm(what) in _norm(doc.read_text()), (
            f'{source} quotes {name}.md: "{what}" is not in docs/{name}.md'
        )
    elif kind == "step":
        steps = {h.split(".")[0] for h in _headings(doc) if h.startswith("Step ")}
        assert f"Step {what}" in steps, f"{source} cites {name}.md step {what}: no 'Step {what}.'"
