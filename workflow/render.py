"""A case -> its LAMMPS input (``in.lammps``) and initial state (``data.lammps``).

The input is assembled from the blocks in ``lammps_inputs/``: the base box,
then one block per effect the case switches on (walls, collisions, gravity),
the wall-data output, the snapshots if asked for, and the ``run``. An effect
that is off leaves no command behind: no pair style at C_I = 0, no gravity
fix at C_E = 0, no dump without ``outputs.dumps``. Placeholders in the
templates are ``@name`` (``string.Template`` with ``@`` as delimiter, since
LAMMPS itself uses ``$``).
"""

from __future__ import annotations

import functools
import hashlib
import math
import string
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .plugin import REPO_ROOT
from .files import num, write_json_atomic
from .schema import (SUBCYCLE_SPEED_CAP, WALL_NAMES, Case, Scene, case_seed, contact_time,
                     encounter_detection_limit, jitter_radius, stiffness)

TEMPLATE_DIR = REPO_ROOT / "lammps_inputs"
WORKFLOW_DIR = Path(__file__).resolve().parent
PLUGIN_SOURCE_DIR = REPO_ROOT / "src_fix"


class _Template(string.Template):
    delimiter = "@"


def _clean(x: float) -> float:
    """Round a derived value to 12 significant digits.

    So that g = 0.05 / 40 prints as 0.00125 and K as 1e6, not
    999999.9999999999; the physics does not see 1e-12.
    """
    return float(f"{x:.12g}")


@dataclass(frozen=True)
class Derived:
    """The values a case derives from its scene (doc/model.md 1).

    Attributes
    ----------
    N : int
        Number of particles.
    r : float
        Radius r = C_r L (length).
    g : float
        Gravity g = C_E v0^2 / (2 L) (length/time^2).
    delta_max : float
        Allowed penetration at the head-on approach speed (length).
    K : float
        Spring constant K = m v_rel^2 / (2 delta_max^2), v_rel = 2 sqrt(2) v0
        (force/length).
    steps : int
        Number of timesteps; with run.adaptive the fewest the run can take,
        duration / dt_max.
    wall_every : int
        Steps between rows of walls.csv.
    walls : dict
        Wall name (A-F) -> face (xlo ...), in the order of the fix.
    contact_time : float
        t_c = pi sqrt(m / (2 K)) (time).
    adaptive : bool
        True if the timestep adapts (run.adaptive): rows, snapshots and the
        end of the run then go by simulated time.
    max_steps : int
        The ``run`` command's step count: ``steps``, or with run.adaptive the
        most the run can take (duration / run.dt and a row), ended by time.
    subcycle : bool
        True if fix nve/subcycle integrates (run.integrator = "subcycle"):
        walls_raw.csv then has its counts too (:func:`wall_columns`).
    video_every : int or None
        Steps between the frames of the video (video.lammpstrj), if the case
        has one (outputs.video).
    video_frames : int or None
        Its number of frames: t = 0 to the end of the run, steps / video_every + 1.
    """

    N: int
    r: float
    g: float
    delta_max: float
    K: float
    steps: int
    wall_every: int
    walls: dict
    dump_first: int | None
    dump_last: int | None
    dump_every: int | None
    contact_time: float = math.nan
    adaptive: bool = False
    max_steps: int = 0
    subcycle: bool = False
    video_every: int | None = None
    video_frames: int | None = None


def derive(scene: Scene) -> Derived:
    """Derived values of ``scene`` (doc/model.md 1)."""
    L = scene.box.L
    p = scene.particles
    col = scene.effects.collisions
    r = _clean(p.C_r * L)
    g = _clean(scene.effects.gravity.C_E * p.v0**2 / (2 * L))
    # head-on approach of two particles with components +-v0 (schema.stiffness)
    K, delta_max = stiffness(scene)
    K = col.K if col.K is not None else _clean(K)
    delta_max = _clean(delta_max)
    run = scene.run
    # an adaptive run counts in steps of dt_max: lower bounds of its steps,
    # rows and snapshots
    step = run.dt if run.adaptive is None else run.adaptive.dt_max
    steps = round(run.duration / step)
    wall_every = max(1, round(scene.outputs.wall_interval / step))
    max_steps = steps if run.adaptive is None else math.ceil(run.duration / run.dt) + wall_every
    walls = {WALL_NAMES[f]: f for f in scene.faces}
    dump_first = dump_last = dump_every = None
    if scene.outputs.dumps is not None:
        d = scene.outputs.dumps
        dump_first = round(d.window[0] * steps)
        dump_last = round(d.window[1] * steps)
        dump_every = max(1, round(d.interval / step))
    video_every = video_frames = None
    if scene.outputs.video is not None:
        video_every = max(1, round(scene.outputs.video.interval / step))
        video_frames = steps // video_every + 1
    return Derived(N=scene.N, r=r, g=g, delta_max=delta_max, K=K, steps=steps,
                   wall_every=wall_every, walls=walls, dump_first=dump_first,
                   dump_last=dump_last, dump_every=dump_every,
                   contact_time=contact_time(scene), adaptive=run.adaptive is not None,
                   max_steps=max_steps, subcycle=run.integrator == "subcycle",
                   video_every=video_every, video_frames=video_frames)


def _block(name: str, **values) -> str:
    text = (TEMPLATE_DIR / f"{name}.lmp").read_text()
    return _Template(text).substitute(values)


#: walls_raw.csv columns of fix nve/subcycle's global vector (run.integrator =
#: "subcycle"): column -> element, counts since the start of the run
SUBCYCLE_COLUMNS = {"contacts_resolved": 1, "rk4_substeps": 2, "wall_hits_resolved": 5,
                    "exact_contacts": 9, "contacts_drawn_ahead": 10}


#: walls_raw.csv columns of the velocity moments (compute reduce vmoments of
#: lammps_inputs/wall_data.lmp): sums over atoms of v_x^k and v_y^k, k = 1..4
MOMENT_COLUMNS = ("sum_vx", "sum_vx2", "sum_vx3", "sum_vx4",
                  "sum_vy", "sum_vy2", "sum_vy3", "sum_vy4")


def wall_columns(walls: dict, dimension: int, adaptive: bool = False,
                 subcycle: bool = False) -> list[str]:
    """Columns of walls_raw.csv (walls.csv without Pwin_W), in order; ``dt`` if adaptive,
    the counts of fix nve/subcycle (:data:`SUBCYCLE_COLUMNS`) if it integrates."""
    cols = ["step", "time"]
    for w in walls:
        cols += [f"I_{w}", f"hits_{w}", f"P_{w}"]
    cols += ["px", "py"] + (["pz"] if dimension == 3 else [])
    cols += ["ke", "pe", "etotal", "encounters", "interacting"]
    cols += list(MOMENT_COLUMNS)
    cols += list(SUBCYCLE_COLUMNS) if subcycle else []
    return cols + (["dt"] if adaptive else [])


def render_input(case: Case) -> str:
    """The LAMMPS input of ``case``, ending with its ``run`` command."""
    s = case.scene
    d = derive(s)
    dim = s.box.dimension
    p = s.particles
    col = s.effects.collisions
    walled = {f[0] for f in d.walls.values()}
    boundary = " ".join("f" if axis in walled else "p" for axis in "xyz"[:dim])
    if dim == 2:
        boundary += " p"
    if s.effects.gravity.C_E > 0:
        gravity_text = f"C_E = {num(s.effects.gravity.C_E)} -> g = C_E v0^2 / (2 L) = {num(d.g)}"
    else:
        gravity_text = "off (C_E = 0)"
    if col.C_I > 0:
        collisions_text = (f"C_I = {num(col.C_I)}, vicinity {num(col.vicinity)}, K = m v_rel^2 "
                           f"/ (2 delta_max^2) = {num(d.K)}\n#              (v_rel = 2 sqrt(2) "
                           f"v0, delta_max = {num(d.delta_max)})")
    else:
        collisions_text = "off (C_I = 0)"
    if d.subcycle and col.C_I == 0:
        integrator_text = "\n#              integrator subcycle: exact free flight (no contacts)"
    elif d.subcycle:
        integrator_text = (f"\n#              integrator subcycle: exact free flight and "
                           f"contacts, else {s.run.substeps} RK4\n#              sub-steps "
                           f"of t_c / {s.run.substeps} a contact, t_c = pi sqrt(m / (2 K)) = "
                           f"{d.contact_time:.4g}")
    else:
        integrator_text = ""
    common = dict(start_text=start_text(s), case_seed=case_seed(s),
                  integrator_text=integrator_text, gravity_text=gravity_text, collisions_text=collisions_text, case_id=case.case_id, scene=case.scene_name, preset=case.preset,
                  L=num(s.box.L), dimension=dim, N=d.N,
                  grid_text=" x ".join(str(n) for n in p.grid),
                  walls=", ".join(f"{w} {f}" for w, f in d.walls.items()) or "none",
                  r=num(d.r), m=num(p.mass), v0=num(p.v0), seed=p.seed,
                  C_E=num(s.effects.gravity.C_E), g=num(d.g), C_I=num(col.C_I),
                  vicinity=num(col.vicinity), K=num(d.K), delta_max=num(d.delta_max),
                  dt=num(s.run.dt), duration=num(s.run.duration),
                  steps=d.steps if not d.adaptive else f"adaptive dt up to {num(s.run.adaptive.dt_max)}: {d.steps} or more")

    # neighbour skin 1.5 r: rebuilds every ~ 1.5 r / (v0 dt) steps, short lists. With
    # fix nve/subcycle the pair style takes its pairs from a cell list of each step,
    # so the skin only sets how often atoms move between ranks and how far the ghost
    # atoms reach: 7 r, for the clusters of a step of 0.05 (doc/fix_nve_subcycle.md)
    subcycled_pairs = d.subcycle and col.C_I > 0
    skin = (7.0 if subcycled_pairs else 1.5) * d.r
    blocks = [_block("base", boundary=boundary, skin=num(_clean(skin)), **common)]
    if d.walls:
        blocks.append(_block("walls", wall_args=" ".join(f"{f} EDGE" for f in d.walls.values())))
    if col.C_I > 0:
        blocks.append(_block("collisions", **common))
    else:
        blocks.append(_block("no_collisions"))
    if s.effects.gravity.C_E > 0:
        blocks.append(_block("gravity", g=num(d.g)))
    if d.subcycle:
        if col.C_I > 0:
            detection_text = (
                f"dt = {num(s.run.dt)} is at most\n# min(vicinity, 2 (vicinity - 1)) 2 r / (2 x "
                f"{SUBCYCLE_SPEED_CAP:g} v0) = {num(_clean(encounter_detection_limit(s)))} "
                f"({SUBCYCLE_SPEED_CAP:g} v0 a generous speed cap),\n# and the fix stops if "
                "2 (v_max dt + |a| dt^2/2) reaches min(vicinity, 2 (vicinity - 1))\n# (r_i + r_j)")
        else:
            detection_text = "with C_I = 0 there is no pair style,\n# no contact, no limit on dt"
        blocks.append(_block("integrate_subcycle", substeps=s.run.substeps,
                             detection_text=detection_text))
    else:
        blocks.append(_block("integrate"))
    if dim == 2:
        blocks.append(_block("flat"))

    # the values of fix ave/time (lammps_inputs/wall_data.lmp), in the order of wall_columns
    # after step, which fix ave/time writes first by itself
    row = ["v_time_row"]
    thermo_walls = []
    for w, _face in enumerate(d.walls):
        row += [f"f_walls[{3 * w + k}]" for k in (1, 2, 3)]
        thermo_walls.append(f"f_walls[{3 * w + 3}]")
    row += [f"c_momentum[{i + 1}]" for i in range(dim)]
    row += ["c_kinetic", "c_thermo_pe", "v_etotal_row"]
    # the pair style's counts directly; without it the variables that are 0
    row += ["c_encounters[1]", "c_encounters[2]"] if col.C_I > 0 else ["v_encounters",
                                                                       "v_interacting"]
    row += [f"c_vmoments[{k + 1}]" for k in range(len(MOMENT_COLUMNS))]
    if d.subcycle:
        row += [f"f_integrate[{k}]" for k in SUBCYCLE_COLUMNS.values()]
    if d.adaptive:
        row.append("v_dt_row")
    blocks.append(_block(
        "wall_data", wall_every=d.wall_every, wall_interval=num(s.outputs.wall_interval),
        thermo_walls=" ".join(thermo_walls), thermo_every=max(1, d.steps // 20),
        dt_variable="\nvariable        dt_row equal dt" if d.adaptive else "",
        row=" ".join(row), header=",".join(wall_columns(d.walls, dim, d.adaptive, d.subcycle))))
    if s.outputs.penetration and col.C_I > 0:
        if d.subcycle:
            blocks.append(_block("penetration_subcycle"))
        else:
            blocks.append(_block("penetration", K=num(d.K)))
    if s.run.adaptive is not None:
        ad = s.run.adaptive
        emax_text = f", nor changes its energy by more than {num(ad.emax)}" if ad.emax else ""
        blocks.append(_block(
            "adaptive", dt_min=num(s.run.dt), dt_max=num(ad.dt_max), xmax=num(ad.xmax),
            emax_text=emax_text, emax_args=f" emax {num(ad.emax)}" if ad.emax else "",
            wall_every=d.wall_every, duration=num(s.run.duration)))
    if s.outputs.dumps is not None and not d.adaptive:
        blocks.append(_block(
            "dumps", dump_first=d.dump_first, dump_last=d.dump_last, dump_every=d.dump_every,
            # stride() never gives the step it is evaluated at: a schedule that begins at
            # step 0 has its first frame from dump_modify first yes
            dump_first_yes=" first yes" if d.dump_first == 0 else "",
            window="-".join(num(x) for x in s.outputs.dumps.window)))
    elif s.outputs.dumps is not None:
        dumps = s.outputs.dumps
        blocks.append(_block(
            "dumps_by_time", interval=num(dumps.interval),
            t_first=num(_clean(dumps.window[0] * s.run.duration)),
            t_last=num(_clean(dumps.window[1] * s.run.duration)),
            window="-".join(num(x) for x in dumps.window)))
    if d.video_every is not None:
        blocks.append(_block("video", video_every=d.video_every, frames=d.video_frames,
                             interval=num(s.outputs.video.interval),
                             fps=s.outputs.video.fps))
    blocks.append(_block("run", steps=d.max_steps))
    return "".join(blocks)


def run_plan(case: Case) -> dict:
    """What the runner must know of a rendered case, written beside in.lammps as ``plan.json``
    (the runner never reads settings back out of the input).

    Returns
    -------
    dict
        ``steps`` (the final ``run N``), ``adaptive`` (``{row_every, duration, dt_max}``
        when fix end_of_run ends the run, else None) and ``end_variables`` (the
        equal-style variables the input defines for the end of the run).
    """
    s, d = case.scene, derive(case.scene)
    end = []
    if s.outputs.penetration and s.effects.collisions.C_I > 0:
        end.append("max_penetration")
    if d.subcycle:
        end.append("max_step_safety")
    adaptive = None
    if s.run.adaptive is not None:
        adaptive = {"row_every": d.wall_every, "duration": s.run.duration,
                    "dt_max": s.run.adaptive.dt_max}
    return {"steps": d.max_steps, "adaptive": adaptive, "end_variables": end}


def start_text(scene: Scene) -> str:
    """The input's comment line on the start and the seeding; empty for the paper's lattice
    with shared seeds (whose input it leaves as it was)."""
    p = scene.particles
    if p.start == "lattice" and p.seeding == "shared":
        return ""
    if p.start == "jittered":
        start = (f"jittered: grid positions displaced uniformly within a "
                 f"{'disc' if scene.box.dimension == 2 else 'ball'} of radius "
                 f"{num(jitter_radius(scene))}, velocity components +-v0")
    elif p.start == "random_directions":
        start = (f"random_directions: grid positions, speed sqrt({scene.box.dimension}) v0 "
                 "in a random direction")
    else:
        start = "lattice (the paper's): grid positions, velocity components +-v0"
    if p.seeding == "shared":
        seeding = f"seeds shared: seed {p.seed} in every case"
    else:
        seeding = (f"seeds per case: seed {p.seed} -> {case_seed(scene)} here, from the "
                   f"SHA-256 of \"{p.seed} {float(scene.effects.gravity.C_E)!r} "
                   f"{float(scene.effects.collisions.C_I)!r}\" (doc/model.md 1)")
    return f"\n#   start      {start}\n#              {seeding}"


def _unit_vectors(rng: np.random.Generator, n: int, dim: int) -> np.ndarray:
    """``n`` directions uniform on the circle (sphere in 3D), shape (n, dim)."""
    u = rng.standard_normal((n, dim))
    return u / np.linalg.norm(u, axis=1, keepdims=True)


def initial_state(scene: Scene) -> tuple[np.ndarray, np.ndarray]:
    """The initial positions and velocities of particles.start (doc/model.md 1), by atom ID.

    All three starts draw from ``numpy.random.default_rng(case_seed(scene))``.
    ``lattice``: grid positions, each velocity component +v0 or -v0 (the signs
    the first draw). ``jittered``: the same signs, then each position displaced
    uniformly within a disc (ball) of radius particles.jitter. ``random_directions``:
    grid positions, each velocity sqrt(dim) v0 in a uniformly random direction.

    Returns
    -------
    x, v : ndarray, shape (N, 3)
        Positions (length; spacing L/n, offset half a spacing) and velocities
        (length/time); z components 0 in 2D.
    """
    L = scene.box.L
    p = scene.particles
    grid = p.grid
    dim = scene.box.dimension
    axes = [(np.arange(n) + 0.5) * (L / n) for n in grid]
    # ID order: x fastest, then y, then z
    mesh = np.meshgrid(*axes, indexing="ij")
    coords = np.stack([m.ravel(order="F") for m in mesh], axis=1)
    n = coords.shape[0]
    x = np.zeros((n, 3))
    x[:, :dim] = coords
    rng = np.random.default_rng(case_seed(scene))
    v = np.zeros_like(x)
    if p.start == "random_directions":
        v[:, :dim] = math.sqrt(dim) * p.v0 * _unit_vectors(rng, n, dim)
        return x, v
    signs = 2 * rng.integers(0, 2, size=(n, dim)) - 1
    v[:, :dim] = signs * p.v0
    if p.start == "jittered":
        # uniform in the ball: a uniform direction, a radius with density ~ rho^(dim - 1)
        radius = jitter_radius(scene) * rng.random(n) ** (1.0 / dim)
        x[:, :dim] += radius[:, None] * _unit_vectors(rng, n, dim)
    return x, v


def render_data(case: Case) -> str:
    """``data.lammps`` (read_data, atom_style sphere) of ``case``."""
    s = case.scene
    d = derive(s)
    L = s.box.L
    x, v = initial_state(s)
    # LAMMPS gives a sphere of atom_style sphere the volume 4/3 pi r^3 in 2D too
    density = s.particles.mass / (4.0 / 3.0 * math.pi * d.r**3)
    zlo, zhi = (0.0, L) if s.box.dimension == 3 else (-0.5, 0.5)
    if s.particles.start == "jittered":
        how = (f"on a grid jittered by up to {num(jitter_radius(s))}, velocity signs and "
               "displacements")
    elif s.particles.start == "random_directions":
        how = "on a grid, velocity directions"
    else:
        how = "on a grid, velocity signs"
    lines = [f"LAMMPS data file of case {case.case_id}, scene {case.scene_name}: N = {d.N} "
             f"{how} from numpy default_rng({case_seed(s)})", "",
             f"{d.N} atoms", "1 atom types", "",
             f"0 {num(L)} xlo xhi", f"0 {num(L)} ylo yhi", f"{num(zlo)} {num(zhi)} zlo zhi", "",
             "Atoms # sphere", ""]
    diameter = num(2 * d.r)
    dens = repr(density)
    for i in range(d.N):
        lines.append(f"{i + 1} 1 {diameter} {dens} {num(x[i, 0])} {num(x[i, 1])} "
                     f"{num(x[i, 2])}")
    lines += ["", "Velocities", ""]
    for i in range(d.N):
        lines.append(f"{i + 1} {num(v[i, 0])} {num(v[i, 1])} {num(v[i, 2])} 0 0 0")
    return "\n".join(lines) + "\n"


#: the code that determines a case's numbers: the plugin, the templates, the
#: renderer (schema, presets, derivation), the runner and what turns its output into
#: summary.json; not the command line, the executors or the studies
NUMBER_CODE = ("workflow/render.py", "workflow/schema.py", "workflow/files.py",
               "workflow/runner.py", "workflow/lmp.py", "workflow/results.py",
               "physics/__init__.py", "physics/quantities.py", "CMakeLists.txt")


def _source_files() -> list[Path]:
    files = sorted(PLUGIN_SOURCE_DIR.glob("*"))
    files += sorted(TEMPLATE_DIR.glob("*.lmp"))
    files += [REPO_ROOT / name for name in NUMBER_CODE]
    return [f for f in files if f.is_file()]


@functools.lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of the code that determines a case's numbers (:data:`NUMBER_CODE`, the plugin
    sources, the templates): one value per checkout."""
    h = hashlib.sha256()
    for path in _source_files():
        h.update(str(path.relative_to(REPO_ROOT)).encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()[:16]


def cache_key(input_text: str, data_text: str) -> str:
    """The identity of one case's run: the code version, its rendered input and data file."""
    h = hashlib.sha256(code_version().encode())
    for chunk in (input_text, data_text):
        h.update(b"\0")
        h.update(chunk.encode())
    return h.hexdigest()[:16]


@dataclass(frozen=True)
class Rendered:
    """What a case's folder starts with, and the hashes that identify it."""

    case: Case
    derived: Derived
    input_text: str
    data_text: str
    code_version: str    # of the checkout (render.code_version)
    cache_key: str       # of this case's run (render.cache_key)

    def write(self, folder: Path) -> None:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / "in.lammps").write_text(self.input_text)
        (folder / "data.lammps").write_text(self.data_text)
        write_json_atomic(folder / "plan.json", run_plan(self.case))


def prepare(case: Case) -> Rendered:
    """Render ``case`` and hash it."""
    text = render_input(case)
    data = render_data(case)
    return Rendered(case, derive(case.scene), text, data, code_version(), cache_key(text, data))
