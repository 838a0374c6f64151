"""A small document model rendered to Markdown and to self-contained HTML, one template each.

A document is a list of blocks, tuples whose first item is the kind:

- ``("h", level, text)``: a heading;
- ``("p", text)``: a paragraph;
- ``("list", [items])``: a bulleted list;
- ``("table", header, rows)``: a table; a cell may be a list of lines, and a
  cell that is a verdict (``reproduced``, ``not reproduced``, ``not
  resolved``) is shown with its mark (:data:`MARKS`) and, in HTML, its colour;
- ``("summary", header, rows)``: the findings summary table (a compact table
  with the HTML id ``findings-summary``);
- ``("figure", path, caption)``: a PNG figure;
- ``("video", path, caption)``: a video, ``path`` relative to the report;
- ``("details", title, [blocks])``: blocks shown on demand (HTML
  ``<details>``; Markdown: a level-3 heading ``title`` and the blocks);
- ``("columns", [blocks], [blocks])``: two columns side by side on a wide
  window, one after the other on a narrow one (Markdown: one after the other).

The two templates are ``templates/report.md.j2`` and ``templates/report.html.j2``
beside this module. HTML embeds figures as base64 PNG and refers to videos by
their relative path, with its CSS inline: the page needs no network. Markdown
links figures and videos relative to the report.
"""

from __future__ import annotations

import base64
from functools import cache
from pathlib import Path

import jinja2

#: a verdict's mark: a shape with its text, so that the verdict does not rest on colour alone
MARKS = {"reproduced": "●", "not reproduced": "✖", "not resolved": "◐", "not applicable": "○"}

KINDS = ("h", "p", "list", "table", "summary", "figure", "video", "details", "columns")

TEMPLATES = Path(__file__).resolve().parent / "templates"


def check_blocks(blocks: list) -> None:
    """Raise ValueError naming the first block of an unknown kind (nested blocks too)."""
    for b in blocks:
        if b[0] not in KINDS:
            raise ValueError(f"unknown block {b[0]!r} (allowed: {', '.join(KINDS)})")
        if b[0] == "details":
            check_blocks(b[2])
        elif b[0] == "columns":
            check_blocks(b[1])
            check_blocks(b[2])


def is_verdict(cell) -> bool:
    """The cell is one of the three verdicts (shown with its mark and colour)."""
    return isinstance(cell, str) and cell in MARKS


def md_cell(cell) -> str:
    """A table cell as Markdown: lines joined by ``<br>``, pipes escaped, verdicts marked."""
    if isinstance(cell, (list, tuple)):
        return "<br>".join(md_cell(c) for c in cell)
    if is_verdict(cell):
        return f"{MARKS[cell]} {cell}"
    return str(cell).replace("|", "\\|").replace("\n", " ")


def relative(path, base: Path | None) -> str:
    """``path`` relative to ``base`` when it lies below it, else as given (POSIX form)."""
    p = Path(path)
    if base is not None and p.is_absolute() == Path(base).is_absolute() and \
            p.is_relative_to(base):
        p = p.relative_to(base)
    return p.as_posix()


def png_data_uri(path) -> str:
    """The PNG file as a ``data:`` URI (the HTML page stands alone)."""
    return "data:image/png;base64," + base64.b64encode(Path(path).read_bytes()).decode("ascii")


def anchor(text: str) -> str:
    """An HTML id made of the letters and digits of ``text`` (``details`` blocks' anchors)."""
    word = "".join(ch if ch.isalnum() else "-" for ch in text.lower())
    return "-".join(filter(None, word.split("-")))[:60] or "section"


@cache
def _environment(autoescape: bool) -> jinja2.Environment:
    env = jinja2.Environment(loader=jinja2.FileSystemLoader(TEMPLATES), autoescape=autoescape,
                             undefined=jinja2.StrictUndefined, trim_blocks=True,
                             lstrip_blocks=True, keep_trailing_newline=True)
    env.filters.update(md_cell=md_cell, relative=relative, png_data_uri=png_data_uri,
                       anchor=anchor)
    env.tests["verdict"] = is_verdict
    env.globals["MARKS"] = MARKS
    return env


def to_markdown(blocks: list, base: Path) -> str:
    """Markdown text; figure and video paths are written relative to ``base``."""
    check_blocks(blocks)
    text = _environment(False).get_template("report.md.j2").render(blocks=blocks, base=base)
    # one blank line between blocks, whatever the nesting left
    while "\n\n\n" in text:
        text = text.replace("\n\n\n", "\n\n")
    return text.strip("\n") + "\n"


def to_html(blocks: list, title: str, base: Path | None = None) -> str:
    """A self-contained HTML page (figures inline as base64 PNG, CSS inline).

    Parameters
    ----------
    blocks : list
        The document (module docstring).
    title : str
        The page title.
    base : Path, optional
        The folder the page is written to: video paths are made relative to it.
    """
    check_blocks(blocks)
    return _environment(True).get_template("report.html.j2").render(
        blocks=blocks, title=title, base=base)
