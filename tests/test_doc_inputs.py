"""Every whole LAMMPS input shown in doc/*.md or kept in examples/ runs with the real plugin.

Convention. In doc/*.md a whole input (one that runs as it stands) is a fenced block opened
with ```` ```lammps ```` on the line right after a marker line

    <!-- runs -->                      or    <!-- runs: FILE [FILE ...] -->

naming the files the input writes. Fragments (the Syntax and Examples lines of a style page)
are plain ```` ``` ```` blocks and are not run; a ```` ```lammps ```` block without the marker,
or a marker without the block, fails the collection test below. Every file examples/in.* is a
whole input. Every style page (doc/pair_*.md, doc/fix_*.md, doc/compute_*.md) must show at
least one whole input that uses its own style.

Each input runs in a folder of its own through the venv's ``lmp`` (the plugin loads by
itself there, doc/pair_harmonic_stochastic.md, "Restrictions"). The inputs of the pages are
written to take a second or two and run as written; those of examples/ (500 time units of the
paper's box) run with each ``run N`` cut to EXAMPLE_STEPS steps. A run passed when lmp exits 0
with neither ERROR nor WARNING, the last thermo row is the input's last step (the sum of its
``run`` lengths), and every file the marker names exists and is not empty.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from plugin_support import REPO, run_lmp

pytestmark = pytest.mark.lammps

DOC = REPO / "doc"
EXAMPLES = REPO / "examples"
EXAMPLE_STEPS = 2000

MARKER = re.compile(r"^<!--\s*runs(?::(?P<files>[^>]*?))?\s*-->\s*$")
RUN = re.compile(r"^(\s*run\s+)(\d+)(.*)$", re.MULTILINE)
STYLE_PAGE = re.compile(r"^# (fix|pair_style|compute) (\S+) command\s*$", re.MULTILINE)


def page_inputs(page: Path) -> list[tuple[str, list[str]]]:
    """The whole inputs of a page: (input text, files it writes); a stray tag or marker raises."""
    lines = page.read_text().splitlines()
    found = []
    for i, line in enumerate(lines):
        marker = MARKER.match(line)
        opens = line.strip() == "```lammps"
        if marker:
            if i + 1 >= len(lines) or lines[i + 1].strip() != "```lammps":
                raise ValueError(f"{page.name}:{i + 1}: a runs marker not followed by ```lammps")
            end = next(j for j in range(i + 2, len(lines)) if lines[j].strip() == "```")
            files = (marker.group("files") or "").split()
            found.append(("\n".join(lines[i + 2:end]) + "\n", files))
        elif opens and (i == 0 or not MARKER.match(lines[i - 1])):
            raise ValueError(f"{page.name}:{i + 1}: a ```lammps block without <!-- runs --> "
                             "before it")
    return found


def all_inputs() -> list:
    params = []
    for page in sorted(DOC.glob("*.md")):
        for k, (text, files) in enumerate(page_inputs(page), start=1):
            params.append(pytest.param(text, files, False, id=f"doc/{page.name}#{k}"))
    for example in sorted(EXAMPLES.glob("in.*")):
        params.append(pytest.param(example.read_text(), [], True, id=f"examples/{example.name}"))
    return params


def last_thermo_step(stdout: str) -> int:
    """The step of the last thermo row LAMMPS printed before its last "Loop time" line."""
    lines = stdout.splitlines()
    loop = max(i for i, s in enumerate(lines) if s.startswith("Loop time of"))
    for line in reversed(lines[:loop]):
        fields = line.split()
        if fields and fields[0].isdigit():
            return int(fields[0])
    raise AssertionError("no thermo row before the last 'Loop time'")


def uses_style(text: str, kind: str, style: str) -> bool:
    """Whether an input defines `style` as a fix / pair_style / compute (its position in the
    command: fix ID group STYLE, compute ID group STYLE, pair_style STYLE)."""
    for line in text.splitlines():
        words = line.split("#", 1)[0].split()
        if kind == "pair_style" and words[:2] == ["pair_style", style]:
            return True
        if kind in ("fix", "compute") and len(words) >= 4 and words[0] == kind and words[3] == style:
            return True
    return False


def test_every_style_page_shows_a_whole_input_of_its_style():
    pages = {}
    for page in sorted(DOC.glob("*.md")):
        title = STYLE_PAGE.search(page.read_text())
        if title:
            pages[page.name] = (title.group(1), title.group(2), page_inputs(page))
    # the plugin's four styles, each with its page
    assert set(pages) >= {"pair_harmonic_stochastic.md", "fix_wall_impulse.md",
                          "fix_nve_subcycle.md", "compute_velocity_moments.md"}
    missing = [name for name, (kind, style, inputs) in pages.items()
               if not any(uses_style(text, kind, style) for text, _ in inputs)]
    assert not missing, f"style pages without a whole input of their style: {missing}"


def test_the_collection_finds_the_markers(tmp_path):
    """The collector itself: a marked block is found with its files, a stray tag is refused."""
    page = tmp_path / "page.md"
    page.write_text("text\n\n<!-- runs: a.csv b.txt -->\n```lammps\nunits lj\nrun 5\n```\n\n"
                    "```\nfix ID all nve\n```\n")
    assert page_inputs(page) == [("units lj\nrun 5\n", ["a.csv", "b.txt"])]
    page.write_text("```lammps\nunits lj\n```\n")
    with pytest.raises(ValueError, match="without <!-- runs -->"):
        page_inputs(page)


@pytest.mark.parametrize("text, files, shorten", all_inputs())
def test_whole_input_runs(tmp_path, text, files, shorten):
    if shorten:
        text = RUN.sub(lambda m: f"{m.group(1)}{min(int(m.group(2)), EXAMPLE_STEPS)}{m.group(3)}",
                       text)
    steps = sum(int(m.group(2)) for m in RUN.finditer(text))
    assert steps > 0, "the input has no run command with a step count"
    proc = run_lmp(text, tmp_path, timeout=60)
    out = proc.stdout + proc.stderr
    assert proc.returncode == 0, out[-3000:]
    assert "ERROR" not in out and "WARNING" not in out, out[-3000:]
    assert last_thermo_step(proc.stdout) == steps
    for name in files:
        path = tmp_path / name
        assert path.is_file() and path.stat().st_size > 0, f"{name} was not written"
