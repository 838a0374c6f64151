"""The report and figures from a tiny real run of the workflow (smoke preset), as ``make run`` does.

Two seeds of (C_E, C_I) = (0.05, 0.5), 5000 steps each, with videos asked
for: the ensemble path (Student t over seeds, pooled fits) and the video
path run on real output of ``python -m workflow run``.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from scipy import stats

from report_support import evidence, summary_row


@pytest.mark.lammps
def test_report_and_figures_from_smoke_run(reported_smoke_run):
    out, stdout = reported_smoke_run
    cases = sorted(p for p in out.iterdir() if (p / "summary.json").is_file())
    assert [c.name for c in cases] == ["CE0.05_CI0.5_seed1", "CE0.05_CI0.5_seed2"]
    assert "report:" in stdout and "2 cases" in stdout
    for name in ("fig2_pressure", "fig3_velocity", "fig4_r2", "fig5_delta_p"):
        assert (out / f"{name}.png").stat().st_size > 10_000
        assert (out / f"{name}.svg").stat().st_size > 10_000
    # each case's record (summary.json) with its analysis results (analysis.json) over it
    summaries = [{**json.loads((c / "summary.json").read_text()),
                  **json.loads((c / "analysis.json").read_text())} for c in cases]
    for c, s in zip(cases, summaries):
        assert s["status"] == "completed"
        assert s["encounters"] > 0 and s["interacting_encounters"] > 0  # collisions happened
        assert np.isfinite(s["mb"]["kT"]) and np.isfinite(s["mb"]["r2"])
        lo, hi = s["delta_p_ci"]
        assert lo < s["analysis"]["delta_p"] < hi
        # the analysis's P_B - P_A from walls.csv is the workflow's over the same window
        assert s["analysis"]["delta_p"] == pytest.approx(s["delta_p"], rel=1e-9)
        assert s["analysis"]["momentum_residual"] < 1e-8
        assert (c / "video.mp4").read_bytes()[4:8] == b"ftyp"

    md = (out / "report.md").read_text()
    # the ensemble's Student-t interval of P_B - P_A is the one over these two seeds
    dp = np.array([s["analysis"]["delta_p"] for s in summaries])
    half = stats.t.ppf(0.975, 1) * dp.std(ddof=1) / math.sqrt(2)
    assert f"{dp.mean():.4g} [{dp.mean() - half:.4g}, {dp.mean() + half:.4g}] (t over 2 seeds)" \
        in md
    # honesty: 0.5 time units cannot relax: a plumbing check, no physics verdict; only the
    # exact momentum identity is judged
    assert summary_row(md, 1)[-1] == "○ not applicable"
    assert "plumbing check" in evidence(md, 1)
    assert "0.5 time units, under two free-flight round trips" in evidence(md, 1)
    with (out / "findings.csv").open(newline="") as fh:
        verdicts = {r["id"]: r["verdict"] for r in csv.DictReader(fh)}
    assert verdicts.pop("identity") == "reproduced"
    assert len(verdicts) >= 15 and set(verdicts.values()) == {"not applicable"}, verdicts
    with (out / "analysis.csv").open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["case_id"] for r in rows] == [c.name for c in cases]
    assert [float(r["mb_r2"]) for r in rows] == [s["mb"]["r2"] for s in summaries]
    # Figures 2-5 and the transients' Figures 6 and 7
    assert (out / "report.html").read_text().count("data:image/png;base64,") == 6
