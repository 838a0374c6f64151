"""report.html of a real smoke run, opened in a real browser (Debian's headless Chromium).

The smoke run (tests/conftest.py: two seeds at (C_E, C_I) = (0.05, 0.5), videos
asked for, then ``python -m report``) is opened through chromedriver at
1400 x 1000 and at a phone's 390 x 844: every image and video must have loaded,
the page must not be wider than the window, the findings summary table and
Figure 2 must be on the first screen at 1400 x 1000, and the console must hold
no error. Chromium missing is a failure with its one-line reason, never a skip.
A page made broken on purpose shows that each of these checks can fail.
"""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import pytest

from report import browser
from report.browser import BrowserError, headless_chromium, page_state

REPO = Path(__file__).resolve().parent.parent
FIGURES = 6    # Figures 2-5 and the transients' 6 and 7
VIDEOS = 2  # one per seed: the scene asked for them (outputs.video = true)


def loaded_everything(state: dict) -> None:
    """Every figure and video of the report was there and decoded."""
    assert len(state["images"]) == FIGURES, state["images"]
    for img in state["images"]:
        assert img["naturalWidth"] > 0 and img["naturalHeight"] > 0, img
    assert len(state["videos"]) == VIDEOS, state["videos"]
    for v in state["videos"]:
        assert v["error"] is None and v["readyState"] >= 2 and v["videoWidth"] > 0, v
    assert state["console_errors"] == []


@pytest.mark.lammps
@pytest.mark.system
def test_report_in_chromium_at_1400_by_1000(reported_smoke_run):
    out, _ = reported_smoke_run
    with headless_chromium(1400, 1000) as driver:
        state = page_state(driver, out / "report.html")
    assert (state["innerWidth"], state["innerHeight"]) == (1400, 1000)
    loaded_everything(state)
    assert {v["src"] for v in state["videos"]} == {"CE0.05_CI0.5_seed1/video.mp4",
                                                   "CE0.05_CI0.5_seed2/video.mp4"}
    assert state["scrollWidth"] <= state["innerWidth"]
    # the first screen: the whole findings summary, and Figure 2 beside it
    summary, fig2 = state["summary"], state["figure2"]
    assert summary is not None and summary["height"] > 0
    assert summary["bottom"] <= 1000
    assert fig2 is not None and fig2["height"] > 0 and fig2["top"] < 1000
    assert fig2["left"] >= summary["right"]  # two columns


@pytest.mark.lammps
@pytest.mark.system
def test_report_in_chromium_at_phone_width(reported_smoke_run):
    out, _ = reported_smoke_run
    with headless_chromium(390, 844) as driver:
        state = page_state(driver, out / "report.html")
    assert state["innerWidth"] == 390
    loaded_everything(state)
    assert state["scrollWidth"] <= state["innerWidth"]
    # one column: Figure 2 below the summary, no wider than the window
    assert state["figure2"]["top"] >= state["summary"]["bottom"]
    assert state["figure2"]["right"] <= state["innerWidth"]


def test_checks_catch_a_broken_page_synthetic(tmp_path):
    """A missing image, an unplayable video, a page too wide: each check sees its fault."""
    (tmp_path / "not_a_video.mp4").write_bytes(b"not a video at all")
    page = tmp_path / "broken.html"
    page.write_text("<!DOCTYPE html><html><head><meta charset='utf-8'><title>broken</title>"
                    "</head><body><table id='findings-summary' style='margin-top:1200px'><tr>"
                    "<td>x</td></tr></table><img alt='Figure 2: missing' src='missing.png'>"
                    "<video src='not_a_video.mp4'></video><div style='width:2000px'>wide</div>"
                    "</body></html>")
    with headless_chromium(1400, 1000) as driver:
        state = page_state(driver, page)
    assert [i["naturalWidth"] for i in state["images"]] == [0]
    assert state["videos"][0]["videoWidth"] == 0 and state["videos"][0]["error"] is not None
    assert state["scrollWidth"] > state["innerWidth"]
    assert state["summary"]["bottom"] > 1000
    assert any("missing.png" in e for e in state["console_errors"]), state["console_errors"]


@pytest.mark.lammps
@pytest.mark.system
def test_screenshot_command_shows_the_first_screen(reported_smoke_run, tmp_path):
    out, _ = reported_smoke_run
    png = tmp_path / "shot.png"
    proc = subprocess.run([sys.executable, "-m", "report.browser",
                           str(out / "report.html"), str(png)], cwd=REPO, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert struct.unpack(">II", png.read_bytes()[16:24]) == (1400, 1000)
    assert "viewport 1400 x 1000" in proc.stdout and "0 console errors" in proc.stdout
    assert f"{FIGURES} of {FIGURES} images and {VIDEOS} of {VIDEOS} videos loaded" in proc.stdout


def test_missing_chromium_is_a_one_line_failure(monkeypatch, tmp_path):
    monkeypatch.setattr(browser, "CHROMIUM", str(tmp_path / "no-chromium"))
    with pytest.raises(BrowserError) as missing:
        with headless_chromium():
            pass
    # what is missing, and what to install
    assert all(w in str(missing.value) for w in ("no-chromium", "not found", "chromium-driver"))
    proc = subprocess.run([sys.executable, "-m", "report.browser",
                           str(tmp_path / "nothing.html"), str(tmp_path / "x.png")], cwd=REPO,
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert all(w in lines[0] for w in ("REPORT", str(tmp_path / "nothing.html"), "not a file",
                                       "OUT/report.html")), lines
