"""The sweep driver (workflow.execute.run_sweep) with a backend of the test's own that runs
nothing: a pure test of the driver's bookkeeping, on synthetic outcomes (no LAMMPS).

A backend can lose track of a case after the case has finished: a Slurm worker job
cancelled between the case's last write (its summary.json, into its final folder) and the
report of it to the sweep. The driver then gets "not run"; the case's folder is complete,
so it is a result, counted completed and kept, not replaced by a failed summary.
"""

from __future__ import annotations

import json
from pathlib import Path

from workflow import files
from workflow.execute import Backend, Outcome, run_sweep
from workflow.schema import load_scene

REPO = Path(__file__).resolve().parent.parent
LOST = "the Slurm worker jobs ended before the case did (12 CANCELLED)"


class LosingBackend(Backend):
    """Writes a completed folder for the cases named in ``finish`` (as a worker does, its
    summary.json last), then reports every case "not run", as a backend whose workers are
    gone does."""

    def __init__(self, finish: set[str]):
        self.finish = finish

    def describe(self) -> str:
        return "a test backend that loses its cases"

    def start(self, out: Path, rendered):
        case_id = rendered.case.case_id
        if case_id in self.finish:
            folder = out / case_id
            folder.mkdir(parents=True, exist_ok=True)
            files.write_json_atomic(folder / "summary.json", {
                "status": "completed", "case_id": case_id, "cache_key": rendered.cache_key})
        return case_id

    def outcome(self, handle) -> Outcome | None:
        return Outcome("not run", error=LOST)


def test_synthetic_case_complete_on_disk_counts_completed_when_the_backend_loses_it(tmp_path):
    cases = load_scene(REPO / "scenes" / "paper.toml", "smoke",
                       [("C_E", 0.05), ("C_I", 0.0), ("seed", [1, 2])]).cases()
    ids = sorted(c.case_id for c in cases)
    assert len(ids) == 2
    finished, lost = ids
    out = tmp_path / "OUT"
    lines: list[str] = []
    report = run_sweep(cases, out, LosingBackend({finished}), bars=False, log=lines.append)
    # the finished case is a result: counted completed, its folder kept as it was
    assert report.completed == [finished] and report.failed == [lost]
    assert json.loads((out / finished / "summary.json").read_text())["status"] == "completed"
    assert any(ln.startswith(f"done {finished}: its folder is complete") and LOST in ln
               for ln in lines), lines
    # the other never finished: failed, with the backend's reason in its summary
    summary = json.loads((out / lost / "summary.json").read_text())
    assert summary["status"] == "failed" and LOST in summary["error"]
    assert f"FAILED {lost}: {LOST}" in lines
    assert report.exit_status == 1


def test_synthetic_finalize_keeps_a_replaced_case_of_other_code_but_not_a_twin(tmp_path):
    """A completed case computed again by the same code (a Dask task run again after its
    worker left, while the first run finished) is not kept in replaced/: the two are the
    same result. One of other code is kept there."""
    from workflow.execute import REPLACED, _finalize

    out = tmp_path / "OUT"

    def folder(name, key, version, status="completed"):
        f = out / name
        f.mkdir(parents=True)
        files.write_json_atomic(f / "summary.json", {"status": status, "case_id": "c",
                                                     "cache_key": key, "code_version": version})
        (f / "walls.csv").write_text(name)
        return f

    folder("c", "k1", "v1")
    _finalize(out, folder(".tmp-c", "k1", "v1"), "c", "k1")
    assert (out / "c" / "walls.csv").read_text() == ".tmp-c" and not (out / REPLACED).exists()
    _finalize(out, folder(".tmp-c", "k2", "v2"), "c", "k2")
    assert (out / "c" / "walls.csv").read_text() == ".tmp-c"
    kept = out / REPLACED / "v1" / "c"
    assert json.loads((kept / "summary.json").read_text())["cache_key"] == "k1"
    assert sorted(p.name for p in out.iterdir()) == ["c", REPLACED]
    # a failed run of the same key never takes the place of a completed one unkept
    _finalize(out, folder(".tmp-c", "k2", "v2", status="failed"), "c")
    kept = out / REPLACED / "v2" / "c"
    assert json.loads((kept / "summary.json").read_text())["status"] == "completed"
