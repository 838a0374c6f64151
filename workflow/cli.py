"""``python -m workflow run|render|list|schema``.

::

    python -m workflow run SCENE [--preset P] [--protocol NAME] [--seed-offset K] [--out DIR]
                               [--jobs N] [--ranks K] [--set key=value ...]
                               [--executor local|dask|slurm] [--scheduler ADDRESS]
                               [--partition P] [--time T] [--cores C] [--memory M]
    python -m workflow render SCENE [--preset P] [--set key=value ...] [--dir DIR]
    python -m workflow list SCENE [--preset P] [--set key=value ...]
    python -m workflow schema

The studies (what accuracy and speed cost) are a layer above: ``python -m studies
accuracy|bench`` (:mod:`studies`); the workflow imports none of them.

Bad input (unknown key, value out of range, a ``render`` that selects more
than one case, an OUT that cannot take the sweep) is one line on stderr and
exit status 2, nothing written. ``run`` exits 1 if a case failed (or
summary.csv could not be written), 130 if interrupted.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from pathlib import Path

from .cli_base import OneLineParser, at_least
from .plugin import load_error
from .schema import PRESETS, SceneError, describe_schema, load_scene, parse_sets


#: the options of --executor slurm: flag, metavar, help (workflow.slurm_executor.SlurmOptions)
SLURM_FLAGS = [
    ("--partition", "P", "sbatch -p (default: the cluster's default partition)"),
    ("--time", "T", "sbatch -t, the job's time limit (default 01:00:00)"),
    ("--cores", "C", "CPUs of a job; it runs C / ranks cases at a time (default: --ranks)"),
    ("--memory", "M", "memory of a job, e.g. 2GB (default 2GB)"),
]


def _parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="workflow", hint=" (see python -m workflow --help)",
                           description="Scenes -> LAMMPS runs of the rarefied gas.")
    sub = parser.add_subparsers(dest="command", required=True)

    def scene_args(p):
        p.add_argument("scene", type=Path, help="a TOML scene file, e.g. scenes/paper.toml")
        p.add_argument("--preset", choices=list(PRESETS), default=None,
                       help="run settings over the scene's own (default: none)")
        p.add_argument("--protocol", default=None, metavar="NAME",
                       help="a named protocol of the scene's [protocols] table (its seeds and "
                       "other sweeps; scenes/paper.toml: paper, decisive); default: the "
                       "scene's own sweep")
        p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                       help="fix a value (short name C_E, C_I, seed, dt, duration, N, or a "
                       "dotted path); a comma list sweeps over it")
        p.add_argument("--seed-offset", type=at_least(0), default=0, metavar="K",
                       help="add K to every case's seed: the same protocol on another block "
                       "of seeds (default 0)")

    run = sub.add_parser("run", help="run every case of the scene")
    scene_args(run)
    run.add_argument("--out", type=Path, default=Path("OUT"), help="output folder (OUT)")
    run.add_argument("--jobs", type=at_least(1), default=None,
                     help="cases at a time (default: cores / ranks)")
    run.add_argument("--ranks", type=at_least(1), default=1, help="MPI ranks per case (1)")
    run.add_argument("--no-bars", action="store_true", help="one line per case, no bars")
    run.add_argument("--executor", choices=["local", "dask", "slurm"], default="local",
                     help="local: child processes of this one (default); dask: one "
                     "dask.distributed task per case; slurm: the same tasks on dask workers "
                     "that are Slurm batch jobs, --jobs of them (doc/scaling.md)")
    run.add_argument("--scheduler", default=None, metavar="ADDRESS",
                     help="with --executor dask: tcp:// or tls://host:port of a running dask "
                     "scheduler, or its scheduler file (.json); default: a LocalCluster of "
                     "--jobs workers (TLS, the loopback only)")
    slurm = run.add_argument_group("--executor slurm (each worker job)")
    for flag, meta, what in SLURM_FLAGS:
        slurm.add_argument(flag, default=None, metavar=meta, help=what,
                           type=at_least(1) if flag == "--cores" else str)

    render = sub.add_parser("render", help="print the LAMMPS input of one case")
    scene_args(render)
    render.add_argument("--dir", type=Path, default=None,
                        help="also write in.lammps and data.lammps into this folder")

    lst = sub.add_parser("list", help="list the cases and their ids")
    scene_args(lst)

    sub.add_parser("schema", help="every scene field with unit, range and description")

    return parser


def _cases(args):
    scene = load_scene(args.scene, args.preset, parse_sets(args.sets), args.protocol,
                       args.seed_offset)
    return scene, scene.cases()


def cmd_list(args) -> int:
    scene, cases = _cases(args)
    sweep = " x ".join(f"{k} ({len(v)})" for k, v in scene.sweep.items()) or "no sweep"
    for extra in scene.also:
        sweep += " + " + " x ".join(f"{k} ({len(v)})" for k, v in extra.items())
    print(f"scene {scene.name} (preset {scene.preset}, protocol {scene.protocol}): "
          f"{len(cases)} case"
          f"{'s' if len(cases) != 1 else ''}, {sweep}")
    from .render import derive

    for case in cases:
        d = derive(case.scene)
        print(f"{case.case_id:28s} C_E={case.scene.effects.gravity.C_E:<6g} "
              f"C_I={case.scene.effects.collisions.C_I:<5g} seed={case.scene.particles.seed:<4d}"
              f" N={d.N:<6d} dt={case.scene.run.dt:<8g} steps={d.steps}")
    return 0


def cmd_render(args) -> int:
    scene, cases = _cases(args)
    if len(cases) != 1:
        open_keys = ", ".join(f"{k} ({len(scene.sweep[k])} values)" for k in scene.open_keys())
        raise SceneError(f"render needs one case, the settings select {len(cases)}: fix the "
                         f"open sweep keys {open_keys} with --set (e.g. --set "
                         f"{scene.open_keys()[0]}={scene.sweep[scene.open_keys()[0]][0]})")
    from .render import prepare

    rendered = prepare(cases[0])
    if args.dir is not None:
        try:
            rendered.write(args.dir)
        except OSError as err:
            raise SceneError(f"--dir {args.dir}: cannot write there ({err.strerror or err}): "
                             "allowed a folder this user can write") from None
    sys.stdout.write(rendered.input_text)
    return 0


def cmd_run(args) -> int:
    if args.scheduler is not None and args.executor != "dask":
        raise SceneError(f"--scheduler {args.scheduler}: needs --executor dask")
    given = [flag for flag, _, _ in SLURM_FLAGS if getattr(args, flag[2:]) is not None]
    if given and args.executor != "slurm":
        flag = given[0]
        raise SceneError(f"{flag} {getattr(args, flag[2:])}: needs --executor slurm")
    if args.scheduler is not None and args.jobs is not None:
        raise SceneError(f"--jobs {args.jobs} with --scheduler: the cluster's workers decide "
                         "how many cases run at a time; allowed --jobs without --scheduler")
    jobs = args.jobs or max(1, (os.cpu_count() or 1) // args.ranks)
    _, cases = _cases(args)
    # LAMMPS skips a plugin that does not load without a word: say why before any case runs
    problem = load_error()
    if problem:
        raise SceneError(problem)

    # a plain kill stops the children too, as Ctrl-C does
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    bars = False if args.no_bars else None
    if args.executor == "slurm":
        from .slurm_executor import SlurmOptions, run_cases_slurm

        given = {flag[2:]: getattr(args, flag[2:]) for flag, _, _ in SLURM_FLAGS
                 if getattr(args, flag[2:]) is not None}
        report = run_cases_slurm(cases, args.out, SlurmOptions(jobs=args.jobs or 1, **given),
                                 ranks=args.ranks, bars=bars)
    elif args.executor == "dask":
        from .dask_executor import run_cases_dask

        report = run_cases_dask(cases, args.out, ranks=args.ranks, scheduler=args.scheduler,
                                workers=jobs, bars=bars)
    else:
        from .execute import run_cases

        report = run_cases(cases, args.out, jobs=jobs, ranks=args.ranks, bars=bars)
    report.print_summary(args.out)
    return report.exit_status


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] in (["bench"], ["accuracy"]):  # the studies are a layer above the workflow
        print(f"error: workflow {argv[0]}: the studies run as python -m studies {argv[0]} "
              "(doc/accuracy.md)", file=sys.stderr)
        return 2
    try:
        args = _parser().parse_args(argv)
        if args.command == "schema":
            print(describe_schema())
            return 0
        return {"run": cmd_run, "render": cmd_render, "list": cmd_list}[args.command](args)
    except SceneError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        # the reader closed the pipe (`... | head`): what it wanted was printed;
        # stdout goes to devnull so that Python's exit flush raises nothing
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        # an interrupt before or after a sweep's own handling (loading a scene)
        print("interrupted", file=sys.stderr)
        return 130
