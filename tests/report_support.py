"""Reading report.md in tests: the findings summary rows and each finding's evidence section."""

from __future__ import annotations


def summary_row(md: str, number: int) -> list[str]:
    """The cells of row ``number`` of the findings summary table (the first table of report.md)."""
    for line in md.splitlines():
        if line.startswith(f"| {number} |"):
            return [c.strip() for c in line.strip().strip("|").split("|")]
    raise AssertionError(f"no summary row {number} in report.md")


def evidence(md: str, number: int) -> str:
    """The evidence section of finding ``number`` (from its heading to the next heading)."""
    lines = md.splitlines()
    start = next((i for i, ln in enumerate(lines) if ln.startswith(f"### {number}. ")), None)
    assert start is not None, f"no evidence section for finding {number} in report.md"
    end = next((i for i in range(start + 1, len(lines)) if lines[i].startswith("#")), len(lines))
    return "\n".join(lines[start:end])
