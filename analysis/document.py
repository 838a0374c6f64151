"""A tiny document model rendered both to Markdown and to self-contained HTML.

Blocks are ``("h", level, text)``, ``("p", text)``, ``("list", [items])``,
``("table", header, rows)`` and ``("figure", path, caption)``. A table cell
may be a list of lines. HTML embeds figures as base64 PNG so the page
stands alone; Markdown links them relative to the report.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path


def _md_cell(cell) -> str:
    if isinstance(cell, (list, tuple)):
        return "<br>".join(_md_cell(c) for c in cell)
    return str(cell).replace("|", "\\|").replace("\n", " ")


def to_markdown(blocks: list, base: Path) -> str:
    """Markdown text; figure paths are written relative to ``base``."""
    out = []
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append("#" * b[1] + " " + b[2])
        elif kind == "p":
            out.append(b[1])
        elif kind == "list":
            out.append("\n".join(f"- {item}" for item in b[1]))
        elif kind == "table":
            header, rows = b[1], b[2]
            lines = ["| " + " | ".join(_md_cell(h) for h in header) + " |",
                     "|" + "|".join("---" for _ in header) + "|"]
            lines += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in rows]
            out.append("\n".join(lines))
        elif kind == "figure":
            rel = Path(b[1]).relative_to(base) if Path(b[1]).is_relative_to(base) else b[1]
            out.append(f"![{b[2]}]({rel})\n\n*{b[2]}*")
        else:
            raise ValueError(f"unknown block {kind!r}")
    return "\n\n".join(out) + "\n"


def _html_cell(cell) -> str:
    if isinstance(cell, (list, tuple)):
        return "<br>".join(_html_cell(c) for c in cell)
    return html.escape(str(cell))


CSS = """body{font-family:sans-serif;max-width:1400px;margin:2em auto;padding:0 1em;color:#222}
table{border-collapse:collapse;font-size:0.82em;margin:1em 0}
th,td{border:1px solid #bbb;padding:3px 6px;vertical-align:top;text-align:left}
th{background:#eee} img{max-width:100%} figcaption{font-style:italic;font-size:0.9em}
.reproduced{background:#dff3df} .not-reproduced{background:#f8dcdc}
.not-resolved{background:#f3f0d8}"""


def to_html(blocks: list, title: str) -> str:
    """A self-contained HTML page (figures inline as base64 PNG)."""
    out = [f"<!DOCTYPE html><html><head><meta charset='utf-8'><title>{html.escape(title)}"
           f"</title><style>{CSS}</style></head><body>"]
    for b in blocks:
        kind = b[0]
        if kind == "h":
            out.append(f"<h{b[1]}>{html.escape(b[2])}</h{b[1]}>")
        elif kind == "p":
            out.append(f"<p>{html.escape(b[1])}</p>")
        elif kind == "list":
            out.append("<ul>" + "".join(f"<li>{html.escape(str(i))}</li>" for i in b[1]) + "</ul>")
        elif kind == "table":
            header, rows = b[1], b[2]
            t = ["<table><tr>" + "".join(f"<th>{_html_cell(h)}</th>" for h in header) + "</tr>"]
            for row in rows:
                cells = []
                for c in row:
                    cls = str(c).replace(" ", "-") if c in ("reproduced", "not reproduced",
                                                           "not resolved") else ""
                    attr = f" class='{cls}'" if cls else ""
                    cells.append(f"<td{attr}>{_html_cell(c)}</td>")
                t.append("<tr>" + "".join(cells) + "</tr>")
            out.append("".join(t) + "</table>")
        elif kind == "figure":
            data = base64.b64encode(Path(b[1]).read_bytes()).decode("ascii")
            out.append(f"<figure><img alt='{html.escape(b[2])}' src='data:image/png;base64,{data}'>"
                       f"<figcaption>{html.escape(b[2])}</figcaption></figure>")
        else:
            raise ValueError(f"unknown block {kind!r}")
    out.append("</body></html>")
    return "\n".join(out) + "\n"
