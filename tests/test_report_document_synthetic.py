"""The report's document model and its short texts, on synthetic blocks and findings.

Every block kind rendered to Markdown and HTML by their templates (escaping,
verdict marks, folded evidence, videos by relative path, figures embedded),
an unknown kind refused by name, and the first screen's short texts derived
from a Finding whose ``summary`` is set or empty.
"""

from __future__ import annotations

import base64

import pytest

from report.document import MARKS, to_html, to_markdown
from analysis.findings import Finding
from report.build import short_claim, short_ours, summary_rows

# the smallest valid PNG: one transparent pixel
PIXEL = base64.b64decode("iVBORw0KGgoAAAANSUhEUgAAAAEAAAABCAYAAAAfFcSJAAAADUlEQVR42mNk"
                         "YPhfDwAChwGA60e6kgAAAABJRU5ErkJggg==")


@pytest.fixture
def blocks(tmp_path):
    (tmp_path / "fig.png").write_bytes(PIXEL)
    return [
        ("h", 1, "Title <b>"),
        ("p", "a < b & c"),
        ("columns", [("summary", ["#", "verdict"], [["1", "reproduced"], ["2", "not resolved"]])],
         [("figure", tmp_path / "fig.png", "Figure 2: pixel")]),
        ("list", ["one", "two"]),
        ("video", tmp_path / "CASE" / "video.mp4", "a video"),
        ("details", "1. evidence", [("table", ["group", "value"],
                                     [["a|b", ["line 1", "line 2"]], [0.25, 3]])]),
    ]


def test_markdown_of_every_block_kind_synthetic(blocks, tmp_path):
    md = to_markdown(blocks, tmp_path)
    assert md.startswith("# Title <b>\n\na < b & c\n\n| # | verdict |\n|---|---|\n")
    assert f"| 1 | {MARKS['reproduced']} reproduced |" in md
    assert f"| 2 | {MARKS['not resolved']} not resolved |" in md
    assert "![Figure 2: pixel](fig.png)" in md
    assert "- one\n- two" in md
    assert "[a video](CASE/video.mp4)" in md
    assert ("### 1. evidence\n\n| group | value |\n|---|---|\n"
            "| a\\|b | line 1<br>line 2 |\n| 0.25 | 3 |") in md
    assert "\n\n\n" not in md


def test_html_of_every_block_kind_synthetic(blocks, tmp_path):
    page = to_html(blocks, "T & t", tmp_path)
    assert "<title>T &amp; t</title>" in page
    assert "<h1>Title &lt;b&gt;</h1>" in page and "<p>a &lt; b &amp; c</p>" in page
    assert page.count('<table id="findings-summary">') == 1
    assert (f'<span class="badge reproduced">{MARKS["reproduced"]} reproduced</span>'
            in page)
    assert 'class="badge not-resolved"' in page
    assert "data:image/png;base64," + base64.b64encode(PIXEL).decode() in page
    assert '<video controls preload="auto" src="CASE/video.mp4"></video>' in page
    assert '<details id="1-evidence"><summary>1. evidence</summary>' in page
    assert "<td>line 1<br>line 2</td>" in page
    assert "<tr><td>0.25</td><td>3</td></tr>" in page  # numbers as they are
    # the columns hold the summary on the left and the figure on the right
    left, right = page.split('<div class="columns">')[1].split('<div class="column">')[1:3]
    assert "findings-summary" in left and "Figure 2: pixel" in right
    assert "http://" not in page and "https://" not in page  # nothing from the network


def test_unknown_block_is_refused_by_name_synthetic(tmp_path):
    with pytest.raises(ValueError) as refused:
        to_markdown([("details", "x", [("chart", 1)])], tmp_path)
    assert all(w in str(refused.value) for w in ("'chart'", "h, p, list")), refused.value
    with pytest.raises(ValueError, match="unknown block 'chart'"):
        to_html([("chart", 1)], "t")


def finding(**kw) -> Finding:
    base = dict(key="k", claim="(a) A claim " + "that goes on " * 10, paper="1; without bars")
    return Finding(**{**base, **kw})


def test_first_screen_texts_from_a_finding_synthetic():
    groups = ["(C_E, C_I) = (0, 0): x = 1 [0, 2] -> reproduced",
              "(C_E, C_I) = (0, 0.1): x = 3 [1, 5] -> not reproduced",
              "(C_E, C_I) = (0, 0.3): x = 1 [-1, 9] -> not resolved",
              "(C_E, C_I) = (0, 0.5): x = 2 [-1, 9] -> not resolved"]
    assert short_ours(finding(ours=groups)) == ("4 groups: 1 reproduced, 1 not reproduced, "
                                                "2 not resolved")
    assert short_ours(finding(ours=groups, summary="x = 2 [1, 3]")) == "x = 2 [1, 3]"
    assert short_ours(finding(ours=["slope = 0.99 [0.77, 1.2] from 20 runs"])) == \
        "slope = 0.99 [0.77, 1.2] from 20 runs"
    assert short_ours(finding(ours=["(C_E, C_I) = (0, 0): x = 1 -> reproduced"])) == \
        "(C_E, C_I) = (0, 0): x = 1"
    assert short_ours(finding(ours=["a: no verdict", "b: none either"])) == \
        "2 groups (see evidence)"
    assert short_ours(finding()) == "no data"
    claim = short_claim(finding())
    assert claim.startswith("(a) A claim that goes on") and claim.endswith(" …")
    assert len(claim) <= 72
    assert short_claim(finding(short="a short claim")) == "a short claim"
    row = summary_rows([finding(verdict="reproduced", ours=groups)])[0]
    assert row[0] == "1" and row[2] == "1" and row[5] == "reproduced"


def test_markdown_links_figures_relative_to_a_relative_out_synthetic():
    """`make run` gives OUT as a relative path: report.md links fig2_pressure.png, not
    OUT/fig2_pressure.png (which would not resolve from the report's own folder)."""
    from pathlib import Path

    from report.document import relative

    assert relative(Path("OUT") / "fig2_pressure.png", Path("OUT")) == "fig2_pressure.png"
    assert relative(Path("/x/OUT/fig2.png"), Path("/x/OUT")) == "fig2.png"
    assert relative(Path("CASE/video.mp4"), Path("OUT")) == "CASE/video.mp4"


def test_headline_names_the_start_and_the_seeding_synthetic():
    from types import SimpleNamespace

    from report.build import start_and_seeding

    def cases(*summaries):
        return [SimpleNamespace(summary=s) for s in summaries]

    per_case = {"start": "lattice", "seeding": "per_case"}
    assert start_and_seeding(cases(per_case, per_case)) == \
        "lattice start, seeds per case (each case its own initial state)"
    # a summary without the keys is the lattice with shared seeds
    assert start_and_seeding(cases({}, {"start": "jittered", "seeding": "shared"})) == \
        "jittered and lattice start, seeds shared (seed k: one initial state at every C_E, C_I)"
