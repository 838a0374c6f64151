"""The scene schema: typed, validated TOML scenes and their sweeps.

A scene is a TOML file with the sections ``box``, ``particles``, ``effects``,
``outputs``, ``run`` and ``sweep`` (see ``scenes/paper.toml``). Every field is
a dataclass field whose metadata carries its unit, its allowed range and a
one-line description; :func:`describe_schema` prints them all
(``python -m workflow schema``). A value of the wrong type, out of range, or a
key the schema does not know is a :class:`SceneError` whose one-line message
names the key by its dotted path (``effects.collisions.C_I``) and says what is
allowed.

Defaults are the paper's values (doc/model.md 1), so a scene states what differs.
Time is in microseconds (the LAMMPS ``units lj`` time unit of the scenes),
length in the units of ``box.L``, mass in the units of ``particles.mass``.
"""

from __future__ import annotations

import copy
import dataclasses
import hashlib
import itertools
import math
import re
import tomllib
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path


class SceneError(ValueError):
    """A scene, preset or ``--set`` value the schema rejects (one-line message)."""


# ---------------------------------------------------------------------------
# field metadata


@dataclass(frozen=True)
class Range:
    """Allowed interval of a number; ``None`` is an open end at infinity."""

    lo: float | None = None
    hi: float | None = None
    lo_open: bool = False
    hi_open: bool = False

    def contains(self, x: float) -> bool:
        if self.lo is not None and (x <= self.lo if self.lo_open else x < self.lo):
            return False
        if self.hi is not None and (x >= self.hi if self.hi_open else x > self.hi):
            return False
        return True

    def describe(self, name: str) -> str:
        def show(x):
            return str(x) if isinstance(x, int) else f"{x:g}"

        parts = []
        if self.lo is not None:
            parts.append(f"{show(self.lo)} {'<' if self.lo_open else '<='} ")
        parts.append(name)
        if self.hi is not None:
            parts.append(f" {'<' if self.hi_open else '<='} {show(self.hi)}")
        return "".join(parts)


def spec(unit: str, doc: str, *, range: Range | None = None, choices: tuple | None = None,
         length: int | None = None, item_length: int | None = None,
         switch: bool = False) -> dict:
    """Field metadata: unit, one-line description, allowed range or choices.

    For a list field, ``range`` and ``choices`` apply to each element and
    ``length`` (if given) is the required number of elements; for a list of
    lists, ``item_length`` is the required length of each inner list. A table
    field with ``switch`` also takes ``true`` (the table with its defaults) or
    ``false`` (no table).
    """
    return {"unit": unit, "doc": doc, "range": range, "choices": choices, "length": length,
            "item_length": item_length, "switch": switch}


def _f(default, unit: str, doc: str, **kw):
    if isinstance(default, list):
        return field(default_factory=lambda d=default: list(d), metadata=spec(unit, doc, **kw))
    return field(default=default, metadata=spec(unit, doc, **kw))


POSITIVE = Range(0.0, None, lo_open=True)

# the data file is written from Python, one line per particle: 1e7 is about a GB
MAX_PARTICLES = 10_000_000
# LAMMPS's limit on the N of `run N` (MAXSMALLINT, src/run.cpp)
MAX_STEPS = 2**31 - 1

# ---------------------------------------------------------------------------
# the sections


@dataclass(frozen=True)
class Box:
    """The simulation box: a square (cube) of side L with walls on its faces."""

    L: float = _f(20.0, "length", "side of the square (2D) or cubic (3D) box", range=POSITIVE)
    dimension: int = _f(2, "-", "2: the paper's square box of unit thickness; 3: a cube",
                        choices=(2, 3))


#: the initial states (doc/model.md 1)
STARTS = ("lattice", "jittered", "random_directions")
#: how a case's seed follows from particles.seed (doc/model.md 1)
SEEDINGS = ("shared", "per_case")
#: particles.jitter's default, as a fraction of the smallest grid spacing
DEFAULT_JITTER_FRACTION = 0.01


@dataclass(frozen=True)
class Particles:
    """The gas: identical soft spheres on a regular grid, velocity components +-v0
    (particles.start: or a start without the lattice's degeneracy)."""

    grid: list[int] = _f([20, 20], "-", "particles per side along x, y (and z): N is their "
                         "product; spacing L/n, offset half a spacing", range=Range(1, 1000))
    C_r: float = _f(0.01, "-", "radius ratio r / L (paper: 1/100)",
                    range=Range(0.0, 0.5, lo_open=True, hi_open=True))
    mass: float = _f(1.0, "mass", "particle mass m (not given in the paper; 1)", range=POSITIVE)
    v0: float = _f(1.0, "length/time", "initial speed per velocity component (each +-v0, "
                   "random sign; with start = random_directions a speed sqrt(dimension) v0)",
                   range=POSITIVE)
    seed: int = _f(1, "-", "seed of the initial state (numpy default_rng) and of the "
                   "encounter draws; with seeding = per_case the case's seed is derived from "
                   "it", range=Range(1, 2**31 - 1))
    start: str = _f("lattice", "-", "initial state. lattice: the paper's, grid positions and "
                    "each velocity component +-v0 (random sign); jittered: the lattice's "
                    "velocities, each position displaced uniformly within a disc (ball in "
                    "3D) of radius particles.jitter; random_directions: grid positions, each "
                    "velocity of the lattice's speed sqrt(dimension) v0 in a uniformly random "
                    "direction (the same kinetic energy). The lattice's particles, before "
                    "they have collided, meet only head-on, which merely swaps their "
                    "velocities; the other two starts have no such degeneracy",
                    choices=STARTS)
    jitter: float | None = _f(None, "length", "with start = jittered: radius of the disc "
                              "(ball) each displacement is uniform in; below (spacing - 2 "
                              "vicinity r) / 2, so that no pair starts within the vicinity "
                              "(nor a sphere on a wall), as on the lattice; null: 0.01 of the "
                              "smallest grid spacing", range=POSITIVE)
    seeding: str = _f("shared", "-", "shared: particles.seed is the seed of every case (seed "
                      "k gives the same initial state at every C_E and C_I); per_case: the "
                      "seed of the initial state and of the encounter draws is derived from "
                      "(seed, C_E, C_I) by SHA-256 (doc/model.md 1), so each case has its own; "
                      "nothing else enters (not dt, stiffness, integrator or start)",
                      choices=SEEDINGS)


@dataclass(frozen=True)
class Gravity:
    """Uniform gravity along +x, from wall A to wall B."""

    C_E: float = _f(0.0, "-", "energy ratio g L / (v0^2 / 2); g = C_E v0^2 / (2 L); "
                    "0: no gravity", range=Range(0.0, 100.0))


@dataclass(frozen=True)
class Collisions:
    """Stochastic soft-sphere collisions (the plugin's pair harmonic/stochastic)."""

    C_I: float = _f(0.0, "-", "interaction parameter: an encounter interacts with probability "
                    "C_I^2; 0: no pair computation at all", range=Range(0.0, 1.0))
    delta_max_over_r: float | None = _f(None, "-", "allowed penetration at the largest "
                                        "approach speed, over r (paper: 0.01); sets K; "
                                        "default 0.01 unless K is given",
                                        range=Range(0.0, 0.5, lo_open=True))
    K: float | None = _f(None, "force/length", "spring constant, instead of "
                         "delta_max_over_r", range=POSITIVE)
    vicinity: float = _f(2.0, "-", "an encounter lasts while the centre distance is below "
                         "vicinity x (r_i + r_j)", range=Range(1.0, 10.0, lo_open=True))


FACES = ("xlo", "xhi", "ylo", "yhi", "zlo", "zhi")
WALL_NAMES = dict(zip(FACES, "ABCDEF"))


@dataclass(frozen=True)
class Walls:
    """Elastic, impulse-counting walls (the plugin's fix wall/impulse)."""

    faces: list[str] | None = _f(None, "-", "walled faces (A xlo, B xhi, C ylo, D yhi, E zlo, "
                                 "F zhi), in pairs; a dimension without walls is periodic; "
                                 "default all", choices=FACES)


@dataclass(frozen=True)
class Effects:
    """The physical effects a scene switches on; an effect that is off costs nothing."""

    gravity: Gravity = field(default_factory=Gravity)
    collisions: Collisions = field(default_factory=Collisions)
    walls: Walls = field(default_factory=Walls)


@dataclass(frozen=True)
class Dumps:
    """Particle snapshots (dump.lammpstrj), for velocity histograms."""

    window: list[float] = _f([0.5, 1.0], "fraction of run.duration", "[start, end] of the "
                             "snapshots (paper: 250-500 of 500 microseconds)",
                             range=Range(0.0, 1.0), length=2)
    interval: float = _f(1.0, "time", "time between snapshots", range=POSITIVE)


@dataclass(frozen=True)
class Video:
    """An MP4 of the whole run (the paper's videos), drawn by ``python -m report``.

    Its frames are their own snapshots, ``video.lammpstrj`` (id, type, x, y and
    the number of interacting contacts of each particle), from t = 0 to the end
    of the run, written only for the chosen cases; ``dump.lammpstrj`` is not
    touched. ``outputs.video = true`` is this table with its defaults (every
    case), ``false`` no video.
    """

    cases: list[list[float]] | None = _f(None, "-", "the [C_E, C_I] pairs that get a video, "
                                         "each a case of the scene file or of the run; "
                                         "null: every case (as outputs.video = true)",
                                         range=Range(0.0, None),
                                         item_length=2)
    seeds: list[int] | None = _f(None, "-", "the seeds of the chosen pairs that get a video, "
                                 "each a seed of the scene file or of the run; null: the "
                                 "first seed of the run if cases are named, else every "
                                 "seed", range=Range(1, 2**31 - 1))
    interval: float = _f(0.5, "time", "time between frames (t = 0 to run.duration, "
                         "duration / interval + 1 frames); a whole number of the case's "
                         "timestep (run.free_flight_dt at C_I = 0 with subcycle)",
                         range=POSITIVE)
    fps: int = _f(16, "frames/s", "frames per second of the MP4: it lasts frames / fps "
                  "seconds (1001 frames at 16: 62.6 s)", range=Range(1, 120))


@dataclass(frozen=True)
class Outputs:
    """What a case records besides walls.csv and summary.json."""

    wall_interval: float = _f(0.1, "time", "time between rows of walls.csv", range=POSITIVE)
    dumps: Dumps | None = _f(None, "-", "snapshots, only if this table is given")
    video: Video | None = _f(None, "-", "a video of the chosen cases, only if this table is "
                             "given (or true: every case)", switch=True)
    penetration: bool = _f(False, "-", "record the largest penetration of an interacting "
                           "contact (summary.json max_penetration); costs about 15% more "
                           "per step")


@dataclass(frozen=True)
class Adaptive:
    """Adaptive timestep (LAMMPS fix dt/reset, recomputed every step; doc/accuracy.md).

    Each step is the longest that moves no particle by more than ``xmax`` and
    (if ``emax`` > 0) changes no particle's energy by more than ``emax``,
    between ``run.dt`` and ``dt_max``. The run then ends at the first row of
    walls.csv at or after ``run.duration``, and rows and snapshots go by
    simulated time.
    """

    dt_max: float = _f(2e-4, "time", "longest step (free flight); a contact can begin on "
                       "such a step, so the contact guard counts steps with it",
                       range=Range(0.0, 1.0, lo_open=True))
    xmax: float = _f(2e-4, "length", "largest displacement of any particle in one step "
                     "(default: delta_max / 10 of the paper's box)", range=POSITIVE)
    emax: float = _f(0.0, "energy", "largest energy change of a particle in one step, "
                     "which shortens the steps in contacts; 0: no such bound",
                     range=Range(0.0, None))


#: fewer steps than this per contact time t_c = pi sqrt(m / (2 K)) are refused
#: unless run.accept_coarse_contacts (DEM practice: 5-50 steps per contact)
MIN_STEPS_PER_CONTACT = 10

#: with run.integrator = "subcycle" no particle is expected faster than this many v0:
#: a generous cap (the initial speed is sqrt(dim) v0 and a Maxwellian at that
#: energy almost never reaches 8 v0) for the encounter-detection guard
SUBCYCLE_SPEED_CAP = 8.0

INTEGRATORS = ("verlet", "subcycle")


@dataclass(frozen=True)
class Run:
    """Time integration: velocity Verlet (LAMMPS fix nve), or exact free flight with
    sub-stepped contacts (the plugin's fix nve/subcycle)."""

    dt: float = _f(1e-5, "time", "timestep (paper: 1e-5); with run.adaptive the shortest "
                   "and the first step", range=Range(0.0, 1.0, lo_open=True))
    duration: float = _f(500.0, "time", "simulated time (paper: 500 microseconds)",
                         range=Range(0.0, 1e6, lo_open=True))
    accept_coarse_contacts: bool = _f(False, "-", "allow a step giving fewer than 10 steps "
                                      "per contact time pi sqrt(m / (2 K)) (accuracy studies)")
    adaptive: Adaptive | None = _f(None, "-", "adaptive timestep (fix dt/reset), only if "
                                   "this table is given")
    integrator: str = _f("verlet", "-", "verlet: velocity Verlet (fix nve), a contact "
                         "resolved by the steps; subcycle: exact free flight over dt, walls "
                         "hit at the exact time, a contact solved exactly (or in "
                         "run.substeps RK4 sub-steps while another overlaps) within the step "
                         "(fix nve/subcycle), so dt need only keep every encounter that "
                         "reaches contact in the vicinity at a step end: dt <= min(vicinity, "
                         "2 (vicinity - 1)) 2 r / (2 x 8 v0), 8 v0 a generous speed cap",
                         choices=INTEGRATORS)
    substeps: int = _f(200, "-", "with run.integrator = subcycle: RK4 sub-steps per contact "
                       "time t_c = pi sqrt(m / (2 K)), each t_c / substeps",
                       range=Range(20, 5000))
    free_flight_dt: float | None = _f(None, "time", "with run.integrator = subcycle and "
                                      "C_I = 0 (no pair style, no contact: the gas flies "
                                      "exactly from wall hit to wall hit) the timestep "
                                      "instead of run.dt, as long as the outputs want "
                                      "(outputs stay on whole steps); null: run.dt",
                                      range=Range(0.0, 1.0, lo_open=True))


@dataclass(frozen=True)
class Scene:
    """One fully specified case (a scene with every sweep key fixed)."""

    name: str = _f("", "-", "name of the scene (default: the file name)")
    description: str = _f("", "-", "what the scene is for")
    box: Box = field(default_factory=Box)
    particles: Particles = field(default_factory=Particles)
    effects: Effects = field(default_factory=Effects)
    outputs: Outputs = field(default_factory=Outputs)
    run: Run = field(default_factory=Run)

    @property
    def N(self) -> int:
        """Number of particles."""
        return math.prod(self.particles.grid)

    @property
    def faces(self) -> list[str]:
        """Walled faces, in the order xlo xhi ylo yhi (zlo zhi)."""
        if self.effects.walls.faces is None:
            return list(FACES[: 2 * self.box.dimension])
        return [f for f in FACES if f in self.effects.walls.faces]


TOP_LEVEL = {f.name for f in dataclasses.fields(Scene)} | {"sweep", "protocols"}

# ---------------------------------------------------------------------------
# short names (sweep keys and --set)

SHORT_NAMES = {
    "C_E": "effects.gravity.C_E",
    "C_I": "effects.collisions.C_I",
    "seed": "particles.seed",
    "dt": "run.dt",
    "duration": "run.duration",
    "N": "particles.grid",
    "integrator": "run.integrator",
}
"""Short name -> dotted path. ``N`` is the total particle count, a perfect
square in 2D (cube in 3D): it sets ``particles.grid`` to ``[n, n]`` with
``n = sqrt(N)``."""

CASE_ID_LABELS = {"C_E": "CE", "C_I": "CI", "seed": "seed", "dt": "dt", "duration": "T", "N": "N",
                  "integrator": ""}

# ---------------------------------------------------------------------------
# presets: values for dotted paths, applied over the scene's own values but
# under its sweep and --set. An optional table (outputs.dumps) is only tuned,
# never created, by a preset.

PRESETS: dict[str, dict[str, object]] = {
    # the paper's settings (doc/model.md 1)
    "paper": {"run.dt": 1e-5, "run.duration": 500.0, "outputs.wall_interval": 0.1,
              "outputs.dumps.interval": 1.0},
    # the accuracy study (doc/accuracy.md, python -m studies accuracy): the cheapest
    # setting within the tolerances is dt = 2e-4 with delta_max / r = 0.1 (K = 1e4,
    # t_c = 0.0222, 111 steps per contact): energy error 1.1e-5 over 5 time units and
    # 8.3e-5 over 40 (paper's setting 2.6e-6, 3.6e-5, both mostly from wall hits
    # during contacts), R^2 - R^2_ref = -0.003 [-0.009, +0.003] at C_I = 0.7, P_B - P_A
    # inside the reference's seed interval; 5000 steps per time unit, 20x fewer than
    # the paper's. dt = 2e-4 at the paper's K = 1e6 (11 steps per contact) gives 7e-4
    # in 5 units. A scene that gives K keeps it (and the contact guard judges dt)
    "fast": {"run.dt": 2e-4, "effects.collisions.delta_max_over_r": 0.1,
             "run.duration": 500.0, "outputs.wall_interval": 0.1,
             "outputs.dumps.interval": 1.0},
    # the paper's springs (K = 1e6, t_c = 2.2e-3) and 500 time units, integrated by
    # fix nve/subcycle: exact free flight in steps of 0.05 (22 contact times; the
    # encounter-detection limit is min(2, 2 (2 - 1)) 0.4 / 16 = 0.05), each contact
    # solved exactly, or in 200 RK4 sub-steps of t_c / 200 while another overlaps or
    # across a step end; 10000 steps, rows every 2, snapshots every 20
    "exact": {"run.integrator": "subcycle", "run.substeps": 200, "run.dt": 0.05,
              "run.free_flight_dt": 0.1,
              "effects.collisions.delta_max_over_r": 0.01, "run.duration": 500.0,
              "outputs.wall_interval": 0.1, "outputs.dumps.interval": 1.0},
    # seconds per case, for tests: 5000 steps
    "smoke": {"run.dt": 1e-4, "run.duration": 0.5, "outputs.wall_interval": 0.01,
              "outputs.dumps.interval": 0.05, "outputs.video.interval": 0.05},
}

# ---------------------------------------------------------------------------
# building dataclasses from TOML tables


def _type_name(tp) -> str:
    origin = typing.get_origin(tp)
    if origin is list:
        return f"a list of {_type_name(typing.get_args(tp)[0])}"
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        tp, "a table")


def _strip_optional(tp):
    args = typing.get_args(tp)
    if typing.get_origin(tp) in (typing.Union, types.UnionType) and type(None) in args:
        rest = [a for a in args if a is not type(None)]
        return rest[0], True
    return tp, False


def _scalar(value, tp, meta: dict, path: str, name: str):
    given = value
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(f"{path} = {value!r}: must be true or false")
        return value
    if tp in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise SceneError(f"{path} = {value!r}: must be {_type_name(tp)}"
                             + _allowed(meta, name))
        if tp is int:
            if isinstance(value, float):
                if not value.is_integer():
                    raise SceneError(f"{path} = {value!r}: must be an integer"
                                     + _allowed(meta, name))
                value = int(value)
        else:
            try:
                value = float(value)
            except OverflowError:  # an integer beyond the largest double
                raise SceneError(f"{path} = {value!r} is out of range" + _allowed(meta, name)) \
                    from None
            if not math.isfinite(value):
                raise SceneError(f"{path} = {value!r}: must be finite" + _allowed(meta, name))
    elif tp is str:
        if not isinstance(value, str):
            raise SceneError(f"{path} = {value!r}: must be a string" + _allowed(meta, name))
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise SceneError(f"{path} = {given!r} is not allowed" + _allowed(meta, name))
    rng = meta.get("range")
    if rng is not None and not rng.contains(value):
        raise SceneError(f"{path} = {given!r} is out of range" + _allowed(meta, name))
    return value


def _allowed(meta: dict, name: str) -> str:
    unit = meta.get("unit")
    unit_text = f" ({unit})" if unit and unit != "-" else ""
    if meta.get("choices") is not None:
        return f": allowed {', '.join(repr(c) for c in meta['choices'])}"
    if meta.get("range") is not None:
        return f": allowed {meta['range'].describe(name)}{unit_text}"
    return ""


def _build(cls, data, path: str):
    """Instantiate dataclass ``cls`` from TOML table ``data``; ``path`` names it."""
    where = path or "the scene"
    if not isinstance(data, dict):
        raise SceneError(f"{where} must be a table, got {data!r}")
    hints = typing.get_type_hints(cls)
    names = {f.name: f for f in dataclasses.fields(cls)}
    for key in data:
        if key not in names:
            raise SceneError(f"unknown key {_join(path, key)} (allowed in {where}: "
                             f"{', '.join(sorted(names))})")
    kwargs = {}
    for name, fld in names.items():
        if name not in data:
            continue
        tp, optional = _strip_optional(hints[name])
        value = data[name]
        dotted = _join(path, name)
        if dataclasses.is_dataclass(tp) and fld.metadata.get("switch") and \
                not isinstance(value, dict):
            if not isinstance(value, bool):
                raise SceneError(f"{dotted} = {value!r}: must be a table, true (every case, "
                                 "the table's defaults) or false")
            kwargs[name] = tp() if value else None
        elif dataclasses.is_dataclass(tp):
            kwargs[name] = _build(tp, value, dotted)
        elif typing.get_origin(tp) is list:
            kwargs[name] = _list(value, tp, fld.metadata, dotted, name)
        else:
            kwargs[name] = _scalar(value, tp, fld.metadata, dotted, name)
    return cls(**kwargs)


def _list(value, tp, meta: dict, dotted: str, name: str) -> list:
    """A list field (``list[x]``, or ``list[list[x]]`` with ``item_length``) from TOML."""
    (elem,) = typing.get_args(tp)
    if not isinstance(value, list):
        raise SceneError(f"{dotted} = {value!r}: must be {_type_name(tp)}"
                         + _allowed(meta, "each"))
    length = meta.get("length")
    if length is not None and len(value) != length:
        raise SceneError(f"{dotted} = {value!r}: must have {length} elements")
    if typing.get_origin(elem) is list:
        inner = meta.get("item_length")
        out = []
        for i, item in enumerate(value):
            if not isinstance(item, list) or (inner is not None and len(item) != inner):
                raise SceneError(f"{dotted}[{i}] = {item!r}: must be a list of {inner} "
                                 f"numbers (e.g. {dotted} = [[0.05, 0.5]])")
            out.append(_list(item, elem, {**meta, "length": None}, f"{dotted}[{i}]", name))
        return out
    return [_scalar(v, elem, meta, f"{dotted}[{i}]", name) for i, v in enumerate(value)]


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _multiple(x: float, of: float) -> int | None:
    """``x / of`` if it is an integer to 1e-9 relative, else None."""
    q = x / of
    if not math.isfinite(q):
        return None
    n = round(q)
    return n if n >= 1 and abs(q - n) <= 1e-9 * max(1.0, abs(q)) else None


def check_scene(scene: Scene) -> None:
    """Cross-field checks the per-field ranges cannot express."""
    dim = scene.box.dimension
    grid = scene.particles.grid
    if len(grid) != dim:
        raise SceneError(f"particles.grid = {grid}: must have {dim} elements (box.dimension)")
    if scene.N > MAX_PARTICLES:
        raise SceneError(f"particles.grid = {grid}: N = {scene.N} particles: allowed N <= "
                         f"{MAX_PARTICLES}")
    spacing = min(scene.box.L / n for n in grid)
    diameter = 2 * scene.particles.C_r * scene.box.L
    if spacing <= diameter:
        raise SceneError(f"particles.C_r = {scene.particles.C_r:g} with particles.grid = {grid}: "
                         f"the diameter 2 C_r L = {diameter:g} must be below the grid spacing "
                         f"L/n = {spacing:g} (neighbours would overlap): allowed C_r < "
                         f"{spacing / (2 * scene.box.L):g}")
    check_start(scene)
    faces = scene.effects.walls.faces
    if faces is not None:
        if len(set(faces)) != len(faces):
            raise SceneError(f"effects.walls.faces = {faces}: a face is given twice")
        for f in faces:
            if FACES.index(f) >= 2 * dim:
                raise SceneError(f"effects.walls.faces = {faces}: {f} is not a face of a "
                                 f"{dim}D box: allowed {', '.join(FACES[:2 * dim])}")
        for lo, hi in zip(FACES[0::2], FACES[1::2]):
            if (lo in faces) != (hi in faces):
                raise SceneError(f"effects.walls.faces = {faces}: {lo} and {hi} go together "
                                 "(a dimension is walled or periodic)")
    col = scene.effects.collisions
    if col.delta_max_over_r is not None and col.K is not None:
        raise SceneError("effects.collisions: give delta_max_over_r or K, not both")
    run = scene.run
    if run.duration < run.dt:
        raise SceneError(f"run.duration = {run.duration:g} is shorter than run.dt = "
                         f"{run.dt:g}: allowed run.duration >= run.dt (at least one step)")
    if run.duration / run.dt > MAX_STEPS + 0.5:
        raise SceneError(f"run.duration / run.dt = {run.duration:g} / {run.dt:g} = "
                         f"{run.duration / run.dt:.4g} steps: allowed at most {MAX_STEPS} "
                         "(LAMMPS's limit on a run)")
    if run.integrator == "subcycle":
        if run.adaptive is not None:
            raise SceneError("run.integrator = 'subcycle' with a run.adaptive table: fix "
                             "nve/subcycle steps a fixed dt (its contacts are sub-stepped): "
                             "allowed run.integrator = 'verlet' with run.adaptive, or no "
                             "run.adaptive")
        check_encounter_detection(scene)
    else:
        check_contact_resolution(scene)
    out = scene.outputs
    if run.adaptive is not None:
        _check_adaptive(scene)
        return
    if _multiple(run.duration, run.dt) is None:
        raise SceneError(f"run.duration = {run.duration:g} must be a whole number of "
                         f"run.dt = {run.dt:g}")
    if _multiple(out.wall_interval, run.dt) is None:
        raise SceneError(f"outputs.wall_interval = {out.wall_interval:g} must be a whole "
                         f"number of run.dt = {run.dt:g}")
    if _multiple(run.duration, out.wall_interval) is None:
        raise SceneError(f"run.duration = {run.duration:g} must be a whole number of "
                         f"outputs.wall_interval = {out.wall_interval:g} (the last row of "
                         "walls.csv is the end of the run)")
    _check_snapshots(scene, on_steps=True)


def _check_snapshots(scene: Scene, on_steps: bool) -> None:
    """The dump window and interval fit the run (``on_steps``: a fixed-step run, whose
    snapshots fall on whole steps)."""
    run, out = scene.run, scene.outputs
    if out.dumps is not None:
        start, end = out.dumps.window
        if not start < end:
            raise SceneError(f"outputs.dumps.window = {out.dumps.window}: start must be "
                             "below end")
        if on_steps and _multiple(out.dumps.interval, run.dt) is None:
            raise SceneError(f"outputs.dumps.interval = {out.dumps.interval:g} must be a "
                             f"whole number of run.dt = {run.dt:g}")
        if out.dumps.interval > (end - start) * run.duration:
            raise SceneError(f"outputs.dumps.interval = {out.dumps.interval:g} is longer than "
                             f"the window ({(end - start) * run.duration:g}): no snapshot")


def check_video(scene: Scene) -> None:
    """The frames of a case's video fall on whole steps and end at the end of the run."""
    run, video = scene.run, scene.outputs.video
    if video is None:
        return
    if scene.box.dimension != 2:
        raise SceneError(f"outputs.video with box.dimension = {scene.box.dimension}: the "
                         "frames draw the square box and its walls A-D: allowed "
                         "box.dimension = 2")
    if run.adaptive is not None:
        raise SceneError("outputs.video with a run.adaptive table: the frames go on whole "
                         "steps of a fixed run.dt: allowed outputs.video without run.adaptive")
    if _multiple(video.interval, run.dt) is None:
        raise SceneError(f"outputs.video.interval = {video.interval:g} must be a whole number "
                         f"of the case's timestep {run.dt:g}" + (
                             " (run.free_flight_dt at C_I = 0)"
                             if run.integrator == "subcycle" and run.free_flight_dt is not None
                             and scene.effects.collisions.C_I == 0 else " (run.dt)"))
    if _multiple(run.duration, video.interval) is None:
        raise SceneError(f"run.duration = {run.duration:g} must be a whole number of "
                         f"outputs.video.interval = {video.interval:g} (the last frame is the "
                         "end of the run)")


def grid_spacing(scene: Scene) -> float:
    """The smallest grid spacing min L / n (length)."""
    return min(scene.box.L / n for n in scene.particles.grid)


def jitter_radius(scene: Scene) -> float | None:
    """The radius of a jittered start's displacements (length), None for another start."""
    p = scene.particles
    if p.start != "jittered":
        return None
    if p.jitter is not None:
        return p.jitter
    return DEFAULT_JITTER_FRACTION * grid_spacing(scene)


def largest_jitter(scene: Scene) -> float:
    """The bound a jitter must stay below (length): (spacing - 2 F r) / 2.

    Two neighbours a spacing s apart, each displaced by less than j, stay more than
    s - 2 j apart: with j below (s - 2 F r) / 2 no pair starts within the vicinity
    F (r_i + r_j), as on the lattice. It also keeps every centre more than r from the
    walls (half a spacing from them on the lattice, F > 1), and inside the box on a
    periodic axis.
    """
    r = scene.particles.C_r * scene.box.L
    return (grid_spacing(scene) - 2 * scene.effects.collisions.vicinity * r) / 2


def check_start(scene: Scene) -> None:
    """particles.start, jitter and seeding fit together and the grid."""
    p = scene.particles
    if p.jitter is not None and p.start != "jittered":
        raise SceneError(f"particles.jitter = {p.jitter:g} with particles.start = "
                         f"{p.start!r}: only a jittered start is displaced: allowed "
                         "particles.jitter with particles.start = 'jittered', or no "
                         "particles.jitter")
    if p.start != "jittered":
        return
    j, bound = jitter_radius(scene), largest_jitter(scene)
    r = p.C_r * scene.box.L
    F = scene.effects.collisions.vicinity
    s = grid_spacing(scene)
    if bound <= 0:
        raise SceneError(f"particles.start = 'jittered' with grid spacing {s:g}: the lattice "
                         f"itself starts pairs within the vicinity F (r_i + r_j) = {2 * F * r:g} "
                         "(vicinity x 2 r): allowed a spacing above vicinity x 2 r, or "
                         "particles.start = 'lattice' or 'random_directions'")
    if not j < bound:
        given = "particles.jitter" if p.jitter is not None else \
            f"the default particles.jitter ({DEFAULT_JITTER_FRACTION:g} spacing)"
        raise SceneError(f"{given} = {j:g} could bring two neighbours (spacing {s:g}) "
                         f"{s - 2 * j:.6g} apart, within the vicinity x 2 r = {2 * F * r:g}: "
                         f"allowed 0 < particles.jitter < (spacing - 2 vicinity r) / 2 = "
                         f"{bound:.6g} (length), which also keeps every sphere off the walls")


def case_seed(scene: Scene) -> int:
    """The seed of the case's initial state and encounter draws (doc/model.md 1).

    ``particles.seeding = "shared"``: particles.seed itself. ``"per_case"``:
    1 + (H mod (2^31 - 1)), H the first 8 bytes (big-endian) of the SHA-256 of
    the ASCII text ``"<seed> <C_E> <C_I>"``, the numbers in Python's shortest
    round-trip form (``repr`` of the float: ``"1 0.05 0.1"``, ``"3 0.0 0.7"``).
    Only C_E and C_I enter, so settings that differ in dt, stiffness or
    integrator keep the same seed at the same (seed, C_E, C_I).
    """
    p = scene.particles
    if p.seeding == "shared":
        return p.seed
    text = f"{p.seed} {float(scene.effects.gravity.C_E)!r} {float(scene.effects.collisions.C_I)!r}"
    h = int.from_bytes(hashlib.sha256(text.encode("ascii")).digest()[:8], "big")
    return 1 + h % (2**31 - 1)


def stiffness(scene: Scene) -> tuple[float, float]:
    """Spring constant K (force/length) and delta_max (length) of ``scene`` (doc/model.md 1).

    K = m v_rel^2 / (2 delta_max^2) with v_rel = 2 sqrt(2) v0, the head-on
    approach of two particles with components +-v0 (reduced mass m/2), and
    delta_max = (delta_max / r) r; or K given and delta_max from the same formula.
    """
    p, col = scene.particles, scene.effects.collisions
    v_rel_sq = 8.0 * p.v0**2
    if col.K is not None:
        return col.K, math.sqrt(p.mass * v_rel_sq / (2 * col.K))
    ratio = 0.01 if col.delta_max_over_r is None else col.delta_max_over_r
    delta_max = ratio * p.C_r * scene.box.L
    return p.mass * v_rel_sq / (2 * delta_max**2), delta_max


def contact_time(scene: Scene) -> float:
    """Duration of a contact, t_c = pi sqrt(m / (2 K)) (time): half a period at reduced mass m/2.

    It does not depend on the approach speed (harmonic contact, doc/model.md 1).
    """
    return math.pi * math.sqrt(scene.particles.mass / (2 * stiffness(scene)[0]))


def longest_step(scene: Scene) -> float:
    """The longest timestep the run can take (time): run.dt, or run.adaptive.dt_max."""
    return scene.run.dt if scene.run.adaptive is None else scene.run.adaptive.dt_max


def check_contact_resolution(scene: Scene) -> None:
    """Refuse fewer than :data:`MIN_STEPS_PER_CONTACT` steps per contact (with collisions).

    A contact can begin on any step, also on the longest an adaptive run takes.
    """
    if scene.effects.collisions.C_I == 0 or scene.run.accept_coarse_contacts:
        return
    t_c, dt = contact_time(scene), longest_step(scene)
    K = stiffness(scene)[0]
    if t_c / dt < MIN_STEPS_PER_CONTACT:
        name = "run.dt" if scene.run.adaptive is None else "run.adaptive.dt_max"
        raise SceneError(
            f"{name} = {dt:g} gives {t_c / dt:.3g} steps per contact (contact time t_c = pi "
            f"sqrt(m / (2 K)) = {t_c:.4g} at K = {K:g}): allowed {name} <= "
            f"{t_c / MIN_STEPS_PER_CONTACT:.3g} ({MIN_STEPS_PER_CONTACT} steps per contact), "
            "or run.accept_coarse_contacts = true")


def encounter_detection_limit(scene: Scene) -> float:
    """Longest dt at which fix nve/subcycle sees every encounter that reaches contact (time).

    In one step two particles move by at most 2 v_max dt relative to each other.
    A pair that enters the vicinity, touches and leaves it again moves by at least
    2 (vicinity - 1)(r_i + r_j), and one crossing it by 2 vicinity (r_i + r_j):
    with 2 v_max dt below min(vicinity, 2 (vicinity - 1))(r_i + r_j) every
    encounter that reaches contact is inside the vicinity at a step end, where
    the pair style sees it (an encounter that begins and touches within one step
    has its decision drawn ahead by the fix, doc/fix_nve_subcycle.md). With
    v_max = :data:`SUBCYCLE_SPEED_CAP` v0: min(vicinity, 2 (vicinity - 1)) 2 r /
    (2 x 8 v0). The fix checks the same at run time with the actual paths.
    """
    r = scene.particles.C_r * scene.box.L
    f = scene.effects.collisions.vicinity
    return min(f, 2 * (f - 1)) * 2 * r / (2 * SUBCYCLE_SPEED_CAP * scene.particles.v0)


def check_encounter_detection(scene: Scene) -> None:
    """With run.integrator = "subcycle", refuse a dt too long to see every encounter begin.

    The contacts are sub-stepped, so the contact guard does not apply; without
    collisions (C_I = 0, no pair style) there is no limit.
    """
    if scene.effects.collisions.C_I == 0:
        return
    limit = encounter_detection_limit(scene)
    dt = scene.run.dt
    if dt > limit:
        raise SceneError(
            f"run.dt = {dt:g} is too long for run.integrator = 'subcycle' to see every "
            f"encounter that reaches contact: allowed run.dt <= {limit:.4g} = min(vicinity, "
            f"2 (vicinity - 1)) 2 r / (2 x {SUBCYCLE_SPEED_CAP:g} v0) at vicinity "
            f"{scene.effects.collisions.vicinity:g}, "
            f"r = {scene.particles.C_r * scene.box.L:g}, v0 = {scene.particles.v0:g} "
            f"({SUBCYCLE_SPEED_CAP:g} v0 a generous speed cap)")


def _check_adaptive(scene: Scene) -> None:
    """Rows and snapshots of an adaptive run go by time: they need only fit the run."""
    run, out = scene.run, scene.outputs
    ad = run.adaptive
    if ad.dt_max < run.dt:
        raise SceneError(f"run.adaptive.dt_max = {ad.dt_max:g} is below run.dt = {run.dt:g} "
                         "(the shortest step): allowed run.adaptive.dt_max >= run.dt")
    if out.wall_interval < ad.dt_max:
        raise SceneError(f"outputs.wall_interval = {out.wall_interval:g} is shorter than "
                         f"run.adaptive.dt_max = {ad.dt_max:g}: allowed at least one step "
                         "per row")
    if out.wall_interval > run.duration:
        raise SceneError(f"outputs.wall_interval = {out.wall_interval:g} is longer than "
                         f"run.duration = {run.duration:g}: allowed <= run.duration")
    _check_snapshots(scene, on_steps=False)


def build_scene(data: dict) -> Scene:
    """Validate one case's table (no sweep) and return the :class:`Scene`."""
    scene = _build(Scene, data, "")
    run = scene.run
    if (run.integrator == "subcycle" and run.free_flight_dt is not None
            and scene.effects.collisions.C_I == 0):
        # nothing limits fix nve/subcycle's step without contacts but the outputs
        scene = dataclasses.replace(scene, run=dataclasses.replace(run, dt=run.free_flight_dt))
    check_scene(scene)
    return scene


# ---------------------------------------------------------------------------
# scenes, sweeps, presets, --set


@dataclass(frozen=True)
class Case:
    """One case of a scene: the validated :class:`Scene` and its identity."""

    case_id: str
    scene_name: str
    preset: str
    swept: dict  # short name or dotted path -> value, for this case
    scene: Scene
    protocol: str = "none"  # the scene's named protocol the case was run under (--protocol)


def _set_path(data: dict, dotted: str, value) -> None:
    keys = dotted.split(".")
    node = data
    for k in keys[:-1]:
        nxt = node.setdefault(k, {})
        if not isinstance(nxt, dict):
            raise SceneError(f"{dotted}: {k} is not a table")
        node = nxt
    node[keys[-1]] = value


def _has_path(data: dict, dotted: str) -> bool:
    node = data
    for k in dotted.split("."):
        if not isinstance(node, dict) or k not in node:
            return False
        node = node[k]
    return True


def _check_key(key: str, origin: str) -> str:
    """Return the dotted path of a sweep/--set key, or a one-line error."""
    if key in SHORT_NAMES:
        return SHORT_NAMES[key]
    node = Scene
    parts = key.split(".")
    for i, part in enumerate(parts):
        hints = typing.get_type_hints(node) if dataclasses.is_dataclass(node) else {}
        if part not in hints:
            raise SceneError(f"{origin}: unknown key {key} (short names: "
                             f"{', '.join(SHORT_NAMES)}; or a dotted path like "
                             "effects.collisions.vicinity)")
        tp, _ = _strip_optional(hints[part])
        switch = {f.name: f for f in dataclasses.fields(node)}[part].metadata.get("switch")
        if dataclasses.is_dataclass(tp) and i == len(parts) - 1 and not switch:
            raise SceneError(f"{origin}: {key} is a table, not a value")
        node = tp
    return key


def _apply(data: dict, key: str, value, origin: str) -> None:
    """Set short name or dotted path ``key`` to ``value`` in the raw table."""
    if key == "N":
        dim = data.get("box", {}).get("dimension", 2) if isinstance(data.get("box"), dict) else 2
        if isinstance(value, bool) or not isinstance(value, int) or value < 1:
            raise SceneError(f"{origin}: N = {value!r} must be a positive integer (the number "
                             f"of particles): allowed 1 <= N <= {MAX_PARTICLES}")
        if value > MAX_PARTICLES:  # before value ** (1 / dim): no float overflow
            raise SceneError(f"{origin}: N = {value} is out of range: allowed 1 <= N <= "
                             f"{MAX_PARTICLES}")
        n = round(value ** (1.0 / dim)) if dim in (2, 3) else 0
        if n < 1 or n**dim != value:
            raise SceneError(f"{origin}: N = {value} must be a perfect "
                             f"{'square' if dim == 2 else 'cube'} in {dim}D (N = n^{dim}, n "
                             "the grid side); set particles.grid for other grids")
        value = [n] * dim
    _set_path(data, _check_key(key, origin), value)


_BARE_WORD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def parse_set_value(text: str):
    """A ``--set`` value: TOML syntax (``0.5``, ``[1, 2]``, ``true``); commas make a list.

    A word that is no TOML value is a string (``integrator=subcycle``), also in
    a comma list (``integrator=verlet,subcycle``).
    """
    for candidate in (text, f"[{text}]" if "," in text and not text.startswith("[") else None):
        if candidate is None:
            continue
        try:
            return tomllib.loads(f"v = {candidate}")["v"]
        except ValueError:  # TOMLDecodeError, or an integer of over 4300 digits
            pass
    if "," in text and not text.startswith("["):
        parts = [part.strip() for part in text.split(",")]
        if all(_BARE_WORD.fullmatch(part) for part in parts):
            return [parse_set_value(part) for part in parts]
    return text


def parse_sets(items: list[str]) -> list[tuple[str, object]]:
    """``["C_I=0.5", "seed=1,2"]`` -> ``[("C_I", 0.5), ("seed", [1, 2])]``."""
    out = []
    for item in items:
        key, sep, text = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise SceneError(f"--set {item!r}: expected key=value (e.g. --set C_I=0.5)")
        _check_key(key, f"--set {key}")
        out.append((key, parse_set_value(text.strip())))
    return out


def _fmt(value) -> str:
    if isinstance(value, float):
        return f"{value:g}"
    if isinstance(value, list):
        return "x".join(_fmt(v) for v in value)
    return str(value)


_FOLDER_NAME = re.compile(r"[A-Za-z0-9_+-][A-Za-z0-9._+-]{0,199}")


def case_id_for(values: dict) -> str:
    """Case id from the case's values: C_E, C_I and seed always, then other swept keys."""
    parts = [f"CE{_fmt(values['C_E'])}", f"CI{_fmt(values['C_I'])}", f"seed{values['seed']}"]
    for key, value in values.items():
        if key in ("C_E", "C_I", "seed"):
            continue
        label = CASE_ID_LABELS.get(key, key.split(".")[-1])
        parts.append(f"{label}{_fmt(value)}")
    return "_".join(parts)


@dataclass
class SceneFile:
    """A parsed scene file: its base table, sweep, and the preset/--set applied."""

    name: str
    preset: str
    base: dict
    sweep: dict  # key -> list of values, in file order
    protocol: str = "none"
    also: list = field(default_factory=list)  # sweeps of the protocol's [[also]]
    # C_E, C_I and seed -> their values in the scene file itself (before --set), which
    # outputs.video.cases and .seeds may name
    file_values: dict = field(default_factory=dict)
    #: added to every case's seed (--seed-offset): the same protocol on another block of seeds
    seed_offset: int = 0

    def sweeps(self) -> list[dict]:
        """The sweep, then each of the protocol's extra sweeps (the sweep with its keys
        replaced), whose cases are added to the first's."""
        out = [self.sweep]
        for extra in self.also:
            merged = {k: v for k, v in self.sweep.items()
                      if SHORT_NAMES.get(k, k) not in {SHORT_NAMES.get(e, e) for e in extra}}
            merged.update(extra)
            out.append(merged)
        return out

    def cases(self) -> list[Case]:
        """Every case of the sweep (and of the protocol's extra sweeps, those not in it
        already), validated; the first key of a sweep varies slowest."""
        cases: list[Case] = []
        seen: set = set()
        for n, sweep in enumerate(self.sweeps()):
            self._add_cases(sweep, cases, seen, extra=n > 0)
        return choose_videos(cases, self.file_values)

    def _add_cases(self, sweep: dict, cases: list, seen: set, extra: bool) -> None:
        keys = list(sweep)
        for combo in itertools.product(*(sweep[k] for k in keys)) if keys else [()]:
            data = copy.deepcopy(self.base)
            for key, value in zip(keys, combo):
                _apply(data, key, value, f"sweep.{key} = {value!r}")
            swept = dict(zip(keys, combo))
            if self.seed_offset:
                seed = data.get("particles", {}).get("seed", 1)
                if isinstance(seed, int) and not isinstance(seed, bool):
                    _set_path(data, "particles.seed", seed + self.seed_offset)
                    for k in swept:
                        if SHORT_NAMES.get(k, k) == "particles.seed":
                            swept[k] = seed + self.seed_offset
            try:
                scene = build_scene(data)
            except SceneError as err:
                where = ", ".join(f"{k} = {v!r}" for k, v in zip(keys, combo))
                raise SceneError(f"{err} (in the case {where})" if where else str(err)) from None
            values = {"C_E": scene.effects.gravity.C_E, "C_I": scene.effects.collisions.C_I,
                      "seed": scene.particles.seed, **swept}
            cid = case_id_for(values)
            if not _FOLDER_NAME.fullmatch(cid):
                # the id is the case's folder in OUT: no "/", "..", spaces or control codes
                raise SceneError(f"sweep: the case id {cid[:80]!r} made of the swept values "
                                 "is not a folder name: allowed up to 200 letters, digits and "
                                 ". _ + -")
            if cid in seen:
                if extra:
                    continue  # an extra sweep of the protocol may repeat a case: run once
                raise SceneError(f"sweep: two cases have the same id {cid}")
            seen.add(cid)
            cases.append(Case(cid, scene.name or self.name, self.preset, swept, scene,
                              self.protocol))

    def open_keys(self) -> list[str]:
        """Sweep keys with more than one value."""
        return [k for k, v in self.sweep.items() if len(v) > 1]


def _sweep_table(table, where: str) -> dict[str, list]:
    """The ``key = [values]`` of a sweep-like table (``sweep``, ``protocols.NAME``), checked:
    known keys, each once, each with a non-empty list."""
    if not isinstance(table, dict):
        raise SceneError(f"{where} must be a table of key = [values]")
    out: dict[str, list] = {}
    for key, values in table.items():
        if isinstance(values, dict):
            raise SceneError(f"{where}.{key}: use a short name ({', '.join(SHORT_NAMES)}) or a "
                             "quoted dotted path as the key, with a list of values")
        canonical = _check_key(key, f"{where}.{key}")  # the dotted path
        for other in out:
            if SHORT_NAMES.get(other, other) == canonical:
                # else the case id would show one value and the case run the other
                raise SceneError(f"{where}.{key}: the same key as {where}.{other} "
                                 f"({canonical}): allowed once in a {where.split('.')[0]}")
        if not isinstance(values, list) or not values:
            raise SceneError(f"{where}.{key} = {values!r}: must be a non-empty list of values")
        out[key] = values
    return out


def _apply_protocol(raw_protocols, protocol: str | None, sweep: dict) -> tuple[str, list]:
    """Put the named protocol's sweep keys over the scene's sweep; its name (or "none") and
    its extra sweeps (``[[protocols.NAME.also]]``)."""
    if not isinstance(raw_protocols, dict):
        raise SceneError("protocols must be a table of named protocols, e.g. "
                         "[protocols.paper] seed = [1]")
    tables, also = {}, {}
    for name, table in raw_protocols.items():
        if not isinstance(table, dict):
            raise SceneError(f"protocols.{name} must be a table of key = [values] (and "
                             "[[protocols.NAME.also]] tables)")
        table = dict(table)
        extra = table.pop("also", [])
        if not (isinstance(extra, list) and all(isinstance(e, dict) for e in extra)):
            raise SceneError(f"protocols.{name}.also must be an array of tables "
                             f"([[protocols.{name}.also]]), each key = [values]")
        tables[name] = _sweep_table(table, f"protocols.{name}")
        also[name] = [_sweep_table(e, f"protocols.{name}.also") for e in extra]
    if protocol is None:
        return "none", []
    if protocol not in tables:
        allowed = ", ".join(tables) if tables else "none: the scene has no [protocols] table"
        raise SceneError(f"--protocol {protocol}: not a protocol of this scene (allowed: "
                         f"{allowed})")
    for key, values in tables[protocol].items():
        canonical = SHORT_NAMES.get(key, key)
        for swept in [k for k in sweep if SHORT_NAMES.get(k, k) == canonical]:
            del sweep[swept]
        sweep[key] = values
    return protocol, also[protocol]
VIDEO_KEYS = ("C_E", "C_I", "seed")


def _numbers(values) -> set:
    """The numbers among ``values`` (a sweep not yet validated may hold anything)."""
    out = set()
    for v in values:
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v):
            out.add(float(v))
    return out


def _file_values(raw: dict, sweep: dict, also: list[dict] = ()) -> dict:
    """C_E, C_I and seed -> the set of their values in a scene file (its sweep, or its value,
    and the values of the protocol's extra sweeps ``also``)."""
    defaults = {dotted: fld.default for dotted, fld, _ in iter_fields()}
    out = {}
    for short in VIDEO_KEYS:
        dotted = SHORT_NAMES[short]
        extra = set().union(*[_numbers(v) for e in also for k, v in e.items()
                              if SHORT_NAMES.get(k, k) == dotted])
        swept = [v for k, v in sweep.items() if SHORT_NAMES.get(k, k) == dotted]
        if swept:
            out[short] = _numbers(swept[0]) | extra
            continue
        node = raw
        for k in dotted.split("."):
            node = node.get(k, None) if isinstance(node, dict) else None
        out[short] = _numbers([defaults[dotted] if node is None else node]) | extra
    return out


def _show(values) -> str:
    return ", ".join(f"{v:g}" for v in sorted(values))


def choose_videos(cases: list[Case], file_values: dict) -> list[Case]:
    """Keep ``outputs.video`` in the cases it chooses only, and check their frames.

    A case is chosen if its (C_E, C_I) is in ``outputs.video.cases`` (or that
    is null) and its seed in ``outputs.video.seeds`` (null: the first seed of
    the run if cases are named, every seed if not). A named pair or seed must
    be a value of the scene file (``file_values``) or of the run.

    Raises
    ------
    SceneError
        A pair or seed that is no case's, or a chosen case whose frames do not
        fall on whole steps (:func:`check_video`).
    """
    if not cases:
        return cases
    run_values = {"C_E": {c.scene.effects.gravity.C_E for c in cases},
                  "C_I": {c.scene.effects.collisions.C_I for c in cases},
                  "seed": {float(c.scene.particles.seed) for c in cases}}
    known = {k: run_values[k] | file_values.get(k, set()) for k in VIDEO_KEYS}
    first_seed = cases[0].scene.particles.seed
    out = []
    for case in cases:
        s = case.scene
        video = s.outputs.video
        if video is None:
            out.append(case)
            continue
        for pair in video.cases or []:
            if pair[0] not in known["C_E"] or pair[1] not in known["C_I"]:
                raise SceneError(f"outputs.video.cases: [{pair[0]:g}, {pair[1]:g}] is not a "
                                 f"case of the scene: allowed [C_E, C_I] with C_E in "
                                 f"{_show(known['C_E'])} and C_I in {_show(known['C_I'])}")
        for seed in video.seeds or []:
            if seed not in known["seed"]:
                raise SceneError(f"outputs.video.seeds: {seed} is not a seed of the scene: "
                                 f"allowed {_show(known['seed'])}")
        pair = [s.effects.gravity.C_E, s.effects.collisions.C_I]
        seeds = video.seeds if video.seeds is not None else (
            [first_seed] if video.cases is not None else None)
        chosen = ((video.cases is None or pair in video.cases)
                  and (seeds is None or s.particles.seed in seeds))
        if not chosen:
            s = dataclasses.replace(s, outputs=dataclasses.replace(s.outputs, video=None))
            out.append(dataclasses.replace(case, scene=s))
            continue
        try:
            check_video(s)
        except SceneError as err:
            raise SceneError(f"{err} (in the case {case.case_id})") from None
        out.append(case)
    return out


def _video_table(raw: dict, preset: str | None) -> None:
    """``outputs.video = true`` -> the table (so a preset can tune it), ``false`` -> none."""
    out = raw.get("outputs")
    if not isinstance(out, dict) or not isinstance(out.get("video"), bool):
        return
    if not out["video"]:
        del out["video"]
        return
    out["video"] = {}
    for dotted, value in PRESETS.get(preset, {}).items():
        if dotted.startswith("outputs.video."):
            out["video"][dotted.rsplit(".", 1)[1]] = value


#: the largest --seed-offset (a seed stays below 2^31 - 1)
MAX_SEED_OFFSET = 10**9


def load_scene(path: str | Path, preset: str | None = None,
               sets: list[tuple[str, object]] | None = None,
               protocol: str | None = None, seed_offset: int = 0) -> SceneFile:
    """Read and validate a scene file, apply a preset and ``--set`` values.

    Parameters
    ----------
    path
        The TOML scene file.
    preset
        A name in :data:`PRESETS`, or None for the scene's own values.
    sets
        ``(key, value)`` pairs (short name or dotted path); a list value sweeps
        over it, a scalar fixes it (and removes it from the sweep).
    protocol
        A name of the scene's ``[protocols]`` table: its ``key = [values]``
        replace the scene's sweep of those keys (before ``sets``).
    seed_offset
        Added to every case's seed (0 <= K <= :data:`MAX_SEED_OFFSET`): the same
        protocol on a disjoint block of seeds.

    Raises
    ------
    SceneError
        With a one-line message naming the offending key.
    """
    path = Path(path)
    if isinstance(seed_offset, bool) or not isinstance(seed_offset, int) or not (
            0 <= seed_offset <= MAX_SEED_OFFSET):
        raise SceneError(f"--seed-offset {seed_offset!r}: allowed an integer 0 <= K <= "
                         f"{MAX_SEED_OFFSET}")
    try:
        with path.open("rb") as fh:
            raw = tomllib.load(fh)
    except FileNotFoundError:
        raise SceneError(f"scene file not found: {path}") from None
    except IsADirectoryError:
        raise SceneError(f"scene file {path} is a folder: allowed a TOML file (e.g. "
                         "scenes/paper.toml)") from None
    except OSError as err:
        raise SceneError(f"scene file {path} cannot be read: {err.strerror}") from None
    except UnicodeDecodeError:
        raise SceneError(f"scene file {path} is not UTF-8 text: allowed a TOML file") from None
    except ValueError as err:  # TOMLDecodeError, or an integer of over 4300 digits
        raise SceneError(f"{path}: invalid TOML: {err}") from None
    for key in raw:
        if key not in TOP_LEVEL:
            raise SceneError(f"unknown key {key} (allowed at the top of a scene: "
                             f"{', '.join(sorted(TOP_LEVEL))})")
    sweep = _sweep_table(raw.pop("sweep", {}), "sweep")
    protocol_name, also = _apply_protocol(raw.pop("protocols", {}), protocol, sweep)
    # the scene must be valid by itself, whatever a preset or --set changes later
    build_scene(copy.deepcopy(raw))
    file_values = _file_values(raw, sweep, also)
    _video_table(raw, None)
    if preset is not None:
        if preset not in PRESETS:
            raise SceneError(f"--preset {preset}: unknown preset (allowed: "
                             f"{', '.join(PRESETS)})")
        for dotted, value in PRESETS[preset].items():
            short = [s for s, d in SHORT_NAMES.items() if d == dotted]
            if dotted in sweep or any(s in sweep for s in short):
                continue  # a sweep is explicit intent: the preset does not override it
            parent = dotted.rsplit(".", 1)[0]
            if parent in ("outputs.dumps", "outputs.video") and not _has_path(raw, parent):
                continue
            if dotted == "effects.collisions.delta_max_over_r" and \
                    _has_path(raw, "effects.collisions.K"):
                continue  # a scene that gives K keeps its stiffness
            _set_path(raw, dotted, value)

    for key, value in sets or []:
        origin = f"--set {key}"
        # a short name and its dotted path are the same key
        canonical = SHORT_NAMES.get(key, key)
        for swept in [k for k in sweep if SHORT_NAMES.get(k, k) == canonical]:
            del sweep[swept]
        if isinstance(value, list) and key not in ("particles.grid", "effects.walls.faces",
                                                    "outputs.dumps.window",
                                                    "outputs.video.cases",
                                                    "outputs.video.seeds"):
            if not value:
                raise SceneError(f"{origin}: empty list: allowed a value or a non-empty list "
                                 "(e.g. --set C_I=0.3,0.5)")
            sweep[key] = value
        else:
            _apply(raw, key, value, origin)

    _video_table(raw, preset)
    # and with them (a sweep's values are checked case by case)
    build_scene(copy.deepcopy(raw))
    name = raw.get("name") or path.stem
    for key, value in sets or []:
        # a --set narrows the protocol's extra sweeps to its values (an extra sweep left
        # without a value of that key is dropped)
        canonical = SHORT_NAMES.get(key, key)
        wanted = value if isinstance(value, list) else [value]
        for extra in also:
            for k in [k for k in extra if SHORT_NAMES.get(k, k) == canonical]:
                extra[k] = [v for v in extra[k] if v in wanted]
    also = [e for e in also if e and all(e.values())]
    return SceneFile(name=name, preset=preset or "none", base=raw, sweep=sweep,
                     protocol=protocol_name, also=also, file_values=file_values,
                     seed_offset=seed_offset)


def iter_fields(cls=Scene, path: str = ""):
    """Yield ``(dotted path, field, type)`` of every leaf field of the schema."""
    hints = typing.get_type_hints(cls)
    for fld in dataclasses.fields(cls):
        tp, _ = _strip_optional(hints[fld.name])
        dotted = _join(path, fld.name)
        if dataclasses.is_dataclass(tp):
            yield from iter_fields(tp, dotted)
        else:
            yield dotted, fld, tp


def describe_schema() -> str:
    """Every field: dotted path, unit, allowed values, default, description."""
    lines = []
    for dotted, fld, tp in iter_fields():
        meta = fld.metadata
        default = fld.default if fld.default is not dataclasses.MISSING else (
            fld.default_factory() if fld.default_factory is not dataclasses.MISSING else "")
        allowed = _allowed(meta, dotted.split(".")[-1]).removeprefix(": allowed ") or "-"
        lines.append(f"{dotted:36s} {meta.get('unit', '-'):24s} {allowed:34s} "
                     f"default {default!r}: {meta.get('doc', '')}")
    lines.append("")
    lines.append("short names (sweep and --set): " + ", ".join(
        f"{k} = {v}" for k, v in SHORT_NAMES.items()) + " (N: the particle count, a perfect "
        "square in 2D, cube in 3D)")
    lines.append("presets: " + "; ".join(
        f"{p}: " + ", ".join(f"{k} = {_fmt(v)}" for k, v in vals.items())
        for p, vals in PRESETS.items()))
    return "\n".join(lines)
