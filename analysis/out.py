"""The cases of run output folders, analysed: the completed ones (``summary.json``), each by
:func:`analysis.case.analyse_case`, several at a time in child processes.

Used by the report (:mod:`report`) and by the studies that read a run's cases
(``python -m studies eos``, ``r2-sensitivity``).
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
import os
from pathlib import Path
from typing import TYPE_CHECKING

from .io import OutputFormatError, case_folders, read_summary

if TYPE_CHECKING:
    from .case import CaseResult


def split_completed(folders: list[Path]) -> tuple[list[Path], list[tuple[str, str]]]:
    """The completed case folders, and ``(case_id, error)`` of the others (summary.json)."""
    completed, failed = [], []
    for folder in folders:
        summary = read_summary(folder / "summary.json")
        if summary.get("status") != "completed":
            failed.append((str(summary.get("case_id", folder.name)),
                           str(summary.get("error", f"status {summary.get('status')!r}"))))
            continue
        completed.append(folder)
    return completed, failed


def analyse_all(folders: list[Path], options: dict, jobs: int | None, say) -> list[CaseResult]:
    """:func:`analyse_case` of every folder, ``jobs`` at a time in child processes (None:
    one per core; 1: in this process), in the folders' order."""
    from .case import analyse_case  # noqa: PLC0415 (SciPy, MDAnalysis: not for a bad OUT)

    jobs = max(1, min(jobs or os.cpu_count() or 1, len(folders)))
    if jobs == 1:
        out = []
        for folder in folders:
            say(f"analysing {folder.name}")
            out.append(analyse_case(folder, **options))
        return out
    results: dict[Path, CaseResult] = {}
    ctx = multiprocessing.get_context("fork")
    with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=ctx) as pool:
        futures = {pool.submit(analyse_case, folder, **options): folder for folder in folders}
        try:
            for fut in concurrent.futures.as_completed(futures):
                folder = futures[fut]
                results[folder] = fut.result()  # a bad file: its error, here
                say(f"analysed {folder.name} ({len(results)} of {len(folders)})")
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return [results[f] for f in folders]


def out_problem(out: Path) -> str | None:
    """Why ``out`` is not a run output folder ("does not exist", "is not a folder"), or None."""
    out = Path(out)
    if not out.exists():
        return "does not exist"
    if not out.is_dir():
        return "is not a folder"
    return None


def read_cases(outs, say=None) -> list[CaseResult]:
    """The completed cases of one or more OUT folders, analysed without writing (no R^2 band).

    Raises
    ------
    OutputFormatError
        An OUT that is not a folder, or a file of a case that does not follow
        doc/output_format.md.
    """
    for out in map(Path, outs):
        what = out_problem(out)
        if what:
            raise OutputFormatError(f"OUT '{out}' {what} (give a folder written by python -m "
                                    "workflow run)")
    completed, _ = split_completed([f for out in outs for f in case_folders(out)])
    return analyse_all(completed, dict(n_null=0, write=False), None, say or (lambda msg: None))
