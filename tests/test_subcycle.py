"""fix nve/subcycle on the real LAMMPS: exact free flight, exact wall hits, sub-stepped contacts.

Each step dt = 0.01 (4.5 contact times) every atom flies its exact
parabola, walls of fix wall/impulse are hit at the crossing time and each
contact of pair harmonic/stochastic is integrated inside the step by RK4 in
sub-steps of t_c / N. The tests compare with references integrated here in
Python (RK4 at t_c / 5000 on the relative coordinate for a pair; for a few
bodies with walls, event-driven: free flight between events, RK4 at t_c / 2000
in contact, every entry, exit and wall hit located by root finding), check the
conserved energy and the momentum identity of the walls, and check that the
event happened (contacts resolved, walls hit) before checking its numbers.

Tolerances, derived (t_c = pi sqrt(m / (2 K)), h = t_c / N, omega h = pi / N):

- The references: RK4's global error at omega h = pi / 5000 is below 1e-13 in
  velocity (measured: 5000 against 10000 sub-steps differ by at most 1e-12
  relative, round-off included), and the entry, exit and turning times are roots
  found to 1e-15 relative.
- The fix at its default N = 200: RK4's error after a contact is
  pi^5 / (120 N^4), about 2e-9 in phase (measured with the reference run at
  N = 200: at most 2.1e-11 in the outgoing velocities, 5e-10 in the duration).
  So outgoing velocities to 1e-8 of the speed, the contact duration (vector [6])
  to 1e-6 and the energy to 1e-9 per contact leave a margin of 100 or more, and
  each is far below what a contact resolved only to a sub-step gives (an entry,
  exit or wall hit taken at a sub-step boundary instead of its root puts an
  error of order (omega h)^2 = 2.5e-4 in the velocities and h / t_c = 5e-3 in the
  duration).
- The largest penetration (vector [7]) to 1e-6: the deepest point located like
  the exit (the reference at N = 200: 1e-11; the grazing contact of depth 4e-7,
  where ulp(10) / delta = 4e-9 limits it: 1.3e-9). A maximum taken only over the
  sub-steps would be short by up to ddot(d) h^2 / 8, ddot(d) = omega^2 delta +
  v_t^2 / d the pair's radial acceleration there: (pi / N)^2 / 8 = 3.1e-5 of delta
  head-on, 8e-4 for the most grazing contact, so 1e-6 tells the two apart.
- The event-driven reference steps box coordinates (about 10), so its round-off
  floor is omega ulp(10) sqrt(sub-steps) = 1e-10 (the pair reference's, in
  relative coordinates, is 100 times lower). Trajectories of a few bodies with
  several contacts and wall hits in one cluster are compared to 1e-7 of the
  speed (the reference itself at N = 200 differs from N = 2000 by at most 4e-9).
- Free flight and walls alone are exact up to round-off: a single atom's energy
  to 1e-12, its path to 1e-9 over 10^4 steps; the momentum identity to 1e-10 of
  the impulses, whatever the contacts (their forces cancel pair by pair).
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from scipy.spatial import cKDTree

from plugin_support import (
    MASS,
    RADIUS,
    atoms_by_id,
    box_commands,
    contact_time,
    encounter_counts,
    fix_vector,
    gravity_of,
    lammps_instance,
    paper_state,
    read_sorted_dump,
    run_lmp,
    run_on_ranks,
    wall_data,
    write_data,
)

from contact_reference import BOX, FACES_2D, FACES_3D, K, ContactReference, _crossing, _root  # noqa: F401
from workflow.lammpstrj import read_dump

LAMMPS = pytest.mark.lammps

TC = contact_time(K)  # 2.221e-3
DT = 0.01
SIGMA = 2 * RADIUS
V_REL = 2.0 * math.sqrt(2.0)
SUBSTEPS = 200  # the fix's default
WALLS_2D = "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE"
WALLS_3D = "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE zlo EDGE zhi EDGE"

# vector of fix nve/subcycle
COUNTS = (
    "contacts",
    "substeps",
    "clusters",
    "largest_cluster",
    "wall_hits",
    "contact_time",
    "deepest",
    "safety",
    "exact_contacts",
    "drawn_ahead",
    "splits",
    "passes",
    "renewed",
)

TOL_VELOCITY = 1e-8  # relative, outgoing velocities of a contact (RK4 at t_c/200: 2e-11)
TOL_DURATION = 1e-6  # relative, vector [6] (located exit: 5e-10)
TOL_DEPTH = 1e-6  # relative, vector [7] (located deepest point: 1e-11)
TOL_RK4 = 1e-9  # relative, what RK4 at t_c/200 may add to an energy


# --- references, in Python ------------------------------------------------


def _rk4_relative(r, v, h, w2, sigma):
    """One RK4 step of r'' = w2 (sigma - |r|) r / |r| (the relative coordinate of a pair)."""

    def acc(q):
        d = math.hypot(q[0], q[1])
        f = w2 * (sigma - d) / d
        return (f * q[0], f * q[1])

    def add(a, b, c):
        return (a[0] + c * b[0], a[1] + c * b[1])

    k1r, k1v = v, acc(r)
    k2r, k2v = add(v, k1v, h / 2), acc(add(r, k1r, h / 2))
    k3r, k3v = add(v, k2v, h / 2), acc(add(r, k2r, h / 2))
    k4r, k4v = add(v, k3v, h), acc(add(r, k3r, h))
    rn = tuple(r[i] + h / 6 * (k1r[i] + 2 * k2r[i] + 2 * k3r[i] + k4r[i]) for i in range(2))
    vn = tuple(v[i] + h / 6 * (k1v[i] + 2 * k2v[i] + 2 * k3v[i] + k4v[i]) for i in range(2))
    return rn, vn


def binary_contact(rel0, vrel0, k=K, mass=MASS, sigma=SIGMA, n_sub=5000):
    """Contact of two equal spheres from their relative position and velocity (2D).

    The relative motion is free (gravity acts on both alike) until the analytic
    entry |rel0 + vrel0 t| = sigma; then RK4 at t_c / n_sub on the relative
    coordinate (reduced mass m / 2) until the exit, located by root finding, as
    is the deepest point. None if the pair never touches.
    """
    w2 = k / (mass / 2)
    a = vrel0[0] ** 2 + vrel0[1] ** 2
    b = rel0[0] * vrel0[0] + rel0[1] * vrel0[1]
    c = rel0[0] ** 2 + rel0[1] ** 2 - sigma**2
    disc = b * b - a * c
    if b >= 0 or disc <= 0:
        return None
    t_in = c / (-b + math.sqrt(disc))
    r = (rel0[0] + vrel0[0] * t_in, rel0[1] + vrel0[1] * t_in)
    v = (float(vrel0[0]), float(vrel0[1]))
    h = contact_time(k, mass) / n_sub
    t, depth, curvature = 0.0, 0.0, 0.0
    while True:
        rn, vn = _rk4_relative(r, v, h, w2, sigma)
        radial0 = r[0] * v[0] + r[1] * v[1]
        radial1 = rn[0] * vn[0] + rn[1] * vn[1]
        if radial0 < 0 <= radial1:  # the deepest point is inside this sub-step

            def radial(s, r=r, v=v):
                q, u = _rk4_relative(r, v, s, w2, sigma)
                return q[0] * u[0] + q[1] * u[1]

            q, u = _rk4_relative(r, v, _root(radial, h), w2, sigma)
            d = math.hypot(*q)
            depth = sigma - d
            curvature = w2 * depth + (u[0] ** 2 + u[1] ** 2) / d  # radial acceleration there
        if math.hypot(*rn) >= sigma and radial1 > 0:
            s = _root(lambda s, r=r, v=v: math.hypot(*_rk4_relative(r, v, s, w2, sigma)[0]) - sigma, h)
            r, v = _rk4_relative(r, v, s, w2, sigma)
            t += s
            return {"t_in": t_in, "duration": t, "r_out": r, "v_out": v, "depth": depth, "curvature": curvature}
        r, v = rn, vn
        t += h


def binary_final_state(x, v, t_end, g=0.0, **kw):
    """Both atoms at t_end: centre of mass in free flight, relative motion from binary_contact."""
    x = np.asarray(x, float)[:, :2]
    v = np.asarray(v, float)[:, :2]
    acc = np.array([g, 0.0])
    xc0, vc0 = x.mean(axis=0), v.mean(axis=0)
    contact = binary_contact(x[0] - x[1], v[0] - v[1], **kw)
    if contact is None:
        rel = (x[0] - x[1]) + (v[0] - v[1]) * t_end
        vrel = v[0] - v[1]
    else:
        t_out = contact["t_in"] + contact["duration"]
        assert t_out < t_end
        vrel = np.array(contact["v_out"])
        rel = np.array(contact["r_out"]) + vrel * (t_end - t_out)
    xc = xc0 + vc0 * t_end + 0.5 * acc * t_end**2
    vc = vc0 + acc * t_end
    return np.array([xc + rel / 2, xc - rel / 2]), np.array([vc + vrel / 2, vc - vrel / 2]), contact


def safety_window(v_max, a_max, dt=DT, vicinity=2.0, radius=RADIUS, substeps=SUBSTEPS):
    """[low, high] for vector [8] after a contact (no external force): 2 v_max dt /
    (min(F, 2 (F - 1)) 2 r) (doc/fix_nve_subcycle.md) up to the fix's documented margin for
    cluster members, twice the largest velocity change in one sub-step (at most a_max t_c / N)."""
    margin = min(vicinity, 2 * (vicinity - 1)) * 2 * radius
    return 2 * v_max * dt / margin, 2 * (v_max + 2 * a_max * TC / substeps) * dt / margin


def check_depth(found, depth, curvature, substeps=SUBSTEPS):
    """Vector [7] against the reference's deepest point, to TOL_DEPTH; the message says how
    far below it a maximum taken over sub-steps only could be (see the module docstring)."""
    h = TC / substeps
    sampled = curvature * h * h / 8 / depth
    assert found == pytest.approx(depth, rel=TOL_DEPTH), (
        f"largest penetration {found!r}, reference {depth!r}: relative {(found - depth) / depth:.3g}"
        f" (a maximum over sub-steps only may be short by up to {sampled:.3g})")


# --- LAMMPS helpers --------------------------------------------------------


def subcycle_input(data, *, dt=DT, ci=1.0, seed=3, k=K, g=0.0, substeps=None, walls=WALLS_2D, dimension=2,
                   pair=True, walls_first=True, vicinity=None, binary=None):
    """Commands of a system integrated by fix integrate (nve/subcycle), in the rendered order."""
    lines = box_commands(data, dt, dimension=dimension)
    lines.append("compute_modify thermo_temp extra/dof 0")  # ke = sum m v^2 / 2, also for N = 1
    if pair:
        extra = f" vicinity {vicinity!r}" if vicinity else ""
        lines += [f"pair_style harmonic/stochastic {ci!r} {seed}{extra}", f"pair_coeff * * {k!r}"]
    else:
        lines.append("comm_modify cutoff 0.5")  # no pair style: silence the ghost-cutoff warning
    if walls and walls_first:
        lines.append(walls)
    if g:
        lines += [f"fix gravity all gravity {g!r} vector 1 0 0", "fix_modify gravity energy yes"]
    lines.append("fix integrate all nve/subcycle" + (f" substeps {substeps}" if substeps else "")
                 + (f" binary {binary}" if binary else ""))
    if walls and not walls_first:
        lines.append(walls)
    if dimension == 2:
        lines.append("fix flat all enforce2d")
    lines += ["variable px_atom atom mass*vx", "variable py_atom atom mass*vy", "variable pz_atom atom mass*vz",
              "compute momentum all reduce sum v_px_atom v_py_atom v_pz_atom"]
    return lines


def subcycle_counts(lmp) -> dict[str, float]:
    return dict(zip(COUNTS, fix_vector(lmp, "integrate", len(COUNTS))))


def sampled_run(lmp, path, steps, every, columns):
    """Run `steps` steps printing `columns` (LAMMPS expressions) every `every` steps; arrays by name."""
    fields = " ".join(f"$({c}:%.17g)" for c in columns)
    lmp.command(f'fix sampler all print {every} "$(step) {fields}" file {path} screen no')
    lmp.command(f"run {steps}")
    lmp.command("unfix sampler")
    rows = np.loadtxt(path, comments="#", ndmin=2)
    return {"step": rows[:, 0], **{c: rows[:, n + 1] for n, c in enumerate(columns)}}


BOX_COLUMNS = ["etotal", "pe", "c_momentum[1]", "c_momentum[2]"] + [f"f_walls[{3 * w + 1}]" for w in range(4)] + [
    "bound(all,xmin)", "bound(all,xmax)", "bound(all,ymin)", "bound(all,ymax)"]


def check_box_run(s, n, g, dt, e0, p0, radius=RADIUS, box=BOX):
    """Energy error, momentum-identity residuals (both relative) and how far an atom got
    outside the walls' reach, over the samples of sampled_run with BOX_COLUMNS."""
    t = s["step"] * dt
    ia, ib, ic, id_ = (s[f"f_walls[{3 * w + 1}]"] for w in range(4))
    rx = (ib - ia) - (n * MASS * g * t - (s["c_momentum[1]"] - p0[0]))
    ry = (id_ - ic) + (s["c_momentum[2]"] - p0[1])
    outside = max((radius - s["bound(all,xmin)"]).max(), (s["bound(all,xmax)"] - (box - radius)).max(),
                  (radius - s["bound(all,ymin)"]).max(), (s["bound(all,ymax)"] - (box - radius)).max())
    return {
        "energy": np.abs(s["etotal"] - e0).max() / abs(e0),
        "rx": np.abs(rx).max() / (ia[-1] + ib[-1]),
        "ry": np.abs(ry).max() / (ic[-1] + id_[-1]),
        "outside": outside,
    }


def assert_box_held(fix: dict, checks: dict) -> None:
    """What every box run must keep: a safe step, every atom inside, the energy to 1e-6 and
    the momentum identity to 1e-10 on both axes (check_box_run's numbers)."""
    assert 0 < fix["safety"] < 1
    assert checks["outside"] <= 1e-12
    assert checks["energy"] <= 1e-6, checks
    assert checks["rx"] <= 1e-10 and checks["ry"] <= 1e-10, checks


def run_box(tmp_path, x, v, steps, every, *, ci, seed, g, box=BOX, dt=DT):
    """A gas in a walled box, sampled with BOX_COLUMNS every `every` steps: the samples, the
    counts, the walls, the end positions and check_box_run's numbers."""
    data = write_data(tmp_path / "box.data", x, v, box=box)
    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, ci=ci, seed=seed, g=g, dt=dt))
        e0, p0 = start(lmp)
        s = sampled_run(lmp, tmp_path / "box.txt", steps, every, BOX_COLUMNS)
        out = {"fix": subcycle_counts(lmp), "counts": encounter_counts(lmp),
               "walls": wall_data(lmp), "x_end": atoms_by_id(lmp, "x"),
               "natoms": lmp.get_natoms()}
    out["checks"] = check_box_run(s, len(x), g, dt, e0, p0, box=box)
    return out


def start(lmp):
    """run 0; the energy and momentum the run starts from."""
    lmp.command("run 0")
    return lmp.get_thermo("etotal"), MASS * atoms_by_id(lmp, "v").sum(axis=0)


def pair_at_contact_geometry(impact, t_in, phi=0.5, v_cm=(0.15, -0.1), centre=(10.0, 10.0), v_rel=V_REL):
    """Two spheres whose relative motion along direction phi touches at t_in with impact parameter b."""
    e = np.array([math.cos(phi), math.sin(phi)])
    p = np.array([-math.sin(phi), math.cos(phi)])
    b = impact * SIGMA
    along = v_rel * t_in + math.sqrt(max(SIGMA**2 - b * b, 0.0))
    rel0 = -along * e + b * p
    vrel = v_rel * e
    c, vc = np.array(centre), np.array(v_cm)
    x = np.array([[*(c + rel0 / 2), 0.0], [*(c - rel0 / 2), 0.0]])
    v = np.array([[*(vc + vrel / 2), 0.0], [*(vc - vrel / 2), 0.0]])
    return x, v


def run_spheres(tmp_path, x, v, steps, g=0.0, substeps=None, k=K, binary=None):
    """A few spheres in the 20 x 20 box with its four walls, sampled at every step end: the
    end state, the counts, the samples (etotal, pe, pair energy) and the largest energy error."""
    data = write_data(tmp_path / "spheres.data", np.asarray(x, float), np.asarray(v, float))
    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, g=g, substeps=substeps, k=k, binary=binary))
        lmp.command("compute epair all pair harmonic/stochastic")
        e0, p0 = start(lmp)
        s = sampled_run(lmp, tmp_path / "spheres.txt", steps, 1, ["etotal", "pe", "c_epair"])
        return {
            "x": atoms_by_id(lmp, "x")[:, :2],
            "v": atoms_by_id(lmp, "v")[:, :2],
            "counts": encounter_counts(lmp),
            "fix": subcycle_counts(lmp),
            "walls": wall_data(lmp),
            "e0": e0,
            "p0": p0,
            "samples": s,
            "energy_error": np.abs(s["etotal"] - e0).max() / abs(e0),
        }


def relative_errors(actual, expected):
    """Per atom |actual - expected| / |expected| (vectors by row)."""
    return np.linalg.norm(actual - expected, axis=1) / np.linalg.norm(expected, axis=1)


# --- a check of the references themselves (no LAMMPS) ----------------------


def test_references_synthetic_head_on_is_analytic_and_both_agree():
    """Head-on the contact is half a harmonic period: duration t_c, depth v_rel / omega,
    velocity reversed; the event-driven reference gives the pair reference's oblique result."""
    head_on = binary_contact((-1.0, 0.0), (V_REL, 0.0))
    omega = math.sqrt(2 * K / MASS)
    assert head_on["t_in"] == pytest.approx((1.0 - SIGMA) / V_REL, rel=1e-15)
    assert head_on["duration"] == pytest.approx(TC, rel=1e-12)
    assert head_on["depth"] == pytest.approx(V_REL / omega, rel=1e-12)
    np.testing.assert_allclose(head_on["v_out"], (-V_REL, 0.0), rtol=0, atol=1e-12)
    x, v = pair_at_contact_geometry(0.6, 0.2037)
    x_pair, v_pair, contact = binary_final_state(x, v, 0.5, g=0.25)
    ref = ContactReference(x, v, g=0.25).advance(0.5)
    assert ref.contacts == 1 and sum(ref.hits.values()) == 0
    # the event-driven reference steps box coordinates (about 10): its round-off floor is
    # omega ulp(10) sqrt(sub-steps) = 1e-10, the pair's (relative coordinates, 0.4) 100 times lower
    np.testing.assert_allclose(ref.v, v_pair, rtol=0, atol=1e-10)
    np.testing.assert_allclose(ref.x, x_pair, rtol=0, atol=1e-10)
    assert ref.contact_time == pytest.approx(contact["duration"], rel=1e-9)
    assert ref.deepest[0] == pytest.approx(contact["depth"], rel=1e-9)
    assert ref.deepest[1] == pytest.approx(contact["curvature"], rel=1e-6)


# --- 1. binary collisions against the reference ----------------------------


@LAMMPS
@pytest.mark.parametrize("binary", ["exact", "rk4"])
@pytest.mark.parametrize("t_in", [0.2037, 0.2089], ids=["inside-a-step", "across-a-step"])
@pytest.mark.parametrize("g", [0.0, gravity_of(10.0)], ids=["no-gravity", "g0.25"])
@pytest.mark.parametrize("impact", [0.0, 0.3, 0.6, 0.9, 0.99])
def test_binary_collision_equals_the_rk4_reference(tmp_path, impact, g, t_in, binary):
    """CI = 1, K = 1e6, v_rel = 2 sqrt(2) at b / 2r = impact, dt = 0.01: the contact begins at
    t_in and lasts about t_c = 0.0022, inside the step [0.20, 0.21] or across t = 0.21. With
    binary exact (the default) every contact is solved exactly (no sub-step): one across a
    step end is stopped there on its orbit and continued from that state in the next step;
    with binary rk4 every contact is sub-stepped."""
    x, v = pair_at_contact_geometry(impact, t_in)
    steps = 50
    x_ref, v_ref, contact = binary_final_state(x, v, steps * DT, g=g)
    out = run_spheres(tmp_path, x, v, steps, g=g, binary=binary)
    fix = out["fix"]
    # the event: one encounter, drawn to interact, one contact resolved, no wall reached
    assert tuple(out["counts"]) == (1, 1, 0)
    assert fix["contacts"] == 1
    solved_exactly = binary == "exact"
    assert fix["exact_contacts"] == (1 if solved_exactly else 0)
    assert (fix["substeps"] == 0) == solved_exactly
    assert fix["drawn_ahead"] == 0  # the pair was in the vicinity at a step end before it touched
    assert fix["wall_hits"] == 0 and sum(out["walls"][w]["hits"] for w in "ABCD") == 0
    assert fix["largest_cluster"] == 2 and fix["clusters"] >= 1
    assert 0 < fix["safety"] < 1
    # a contact across t = 0.21 is in progress there: its spring energy is in pe at that step
    steps_in_contact = out["samples"]["step"][out["samples"]["c_epair"] > 0]
    if t_in == 0.2089:
        assert list(steps_in_contact) == [21]
    else:
        assert len(steps_in_contact) == 0
    assert relative_errors(out["v"], v_ref).max() <= TOL_VELOCITY, (out["v"], v_ref)
    np.testing.assert_allclose(out["x"], x_ref, rtol=0, atol=TOL_VELOCITY)
    assert fix["contact_time"] == pytest.approx(contact["duration"], rel=TOL_DURATION)
    check_depth(fix["deepest"], contact["depth"], contact["curvature"])
    energy = out["samples"]["etotal"]
    assert np.abs(energy - out["e0"]).max() / abs(out["e0"]) <= TOL_RK4
    if solved_exactly:
        # exact to round-off: measured 1.2e-12 of the velocities (the reference's own error at
        # t_c / 5000), 4e-13 of the duration, 5e-12 of the depth, 1.3e-15 of the energy.
        # Across a step end the state in mid-contact is kept in box coordinates (about 10):
        # their round-off, 1e-15, in the overlap costs K (R - r) 1e-15 = 2e-12 of the spring
        # energy (measured 1.2e-12 to 2.7e-12 of the total), which the continuation keeps
        assert relative_errors(out["v"], v_ref).max() <= 1e-11
        assert fix["contact_time"] == pytest.approx(contact["duration"], rel=1e-11)
        assert fix["deepest"] == pytest.approx(contact["depth"], rel=1e-10)
        energy_floor = 1e-14 if t_in == 0.2037 else 5e-12
        assert np.abs(energy - out["e0"]).max() / abs(out["e0"]) <= energy_floor


@LAMMPS
def test_run_ending_inside_a_contact_changes_nothing(tmp_path):
    """A contact across t = 0.21 (b / 2r = 0.6, g = 0.25) with the run stopped at step 21, in
    mid-contact: there the pair's spring energy is in pe but no force is on the atoms but
    gravity's; the run continued equals the run of 50 steps."""
    g = gravity_of(10.0)
    x, v = pair_at_contact_geometry(0.6, 0.2089)
    whole = run_spheres(tmp_path, x, v, 50, g=g)
    data = write_data(tmp_path / "pair.data", x, v)
    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, g=g))
        lmp.commands_list(["compute epair all pair harmonic/stochastic", "variable epair equal c_epair", "run 21"])
        loaded = lmp.extract_variable("epair")
        force = atoms_by_id(lmp, "f")[:, :2]
        overlap = SIGMA - np.linalg.norm(np.subtract(*atoms_by_id(lmp, "x")[:, :2]))
        lmp.command("run 29")
        x_end, v_end = atoms_by_id(lmp, "x")[:, :2], atoms_by_id(lmp, "v")[:, :2]
        fix = subcycle_counts(lmp)
    assert overlap > 0 and loaded == pytest.approx(0.5 * K * overlap**2, rel=1e-9)
    np.testing.assert_array_equal(force, [[MASS * g, 0.0], [MASS * g, 0.0]])
    assert fix["contacts"] == 1 == whole["fix"]["contacts"]
    assert fix["contact_time"] == pytest.approx(whole["fix"]["contact_time"], rel=1e-12)
    np.testing.assert_allclose(v_end, whole["v"], rtol=0, atol=1e-13)
    np.testing.assert_allclose(x_end, whole["x"], rtol=0, atol=1e-13)


@LAMMPS
def test_substeps_set_the_rk4_resolution(tmp_path):
    """binary rk4, b / 2r = 0.9 with N = 50, 200 (default and explicit), 1000 sub-steps of t_c / N: the
    sub-step count follows N, the error falls with N (RK4: N^-4; 2e-8 at N = 50, measured with
    the reference run at N = 50); duration and penetration stay located to 1e-6."""
    x, v = pair_at_contact_geometry(0.9, 0.2037)
    x_ref, v_ref, contact = binary_final_state(x, v, 0.5)
    by_n = {n: run_spheres(tmp_path, x, v, 50, substeps=n, binary="rk4") for n in (50, 200, 1000)}
    default = run_spheres(tmp_path, x, v, 50, binary="rk4")
    np.testing.assert_array_equal(default["x"], by_n[200]["x"])
    np.testing.assert_array_equal(default["v"], by_n[200]["v"])
    assert all(default["fix"][key] == by_n[200]["fix"][key] for key in COUNTS)
    errors = {}
    for n, out in by_n.items():
        fix = out["fix"]
        assert fix["contacts"] == 1
        expected = n * contact["duration"] / TC  # sub-steps inside the contact
        assert math.floor(expected) - 1 <= fix["substeps"] <= 2 * expected + 10, (n, fix["substeps"], expected)
        errors[n] = relative_errors(out["v"], v_ref).max()
        check_depth(fix["deepest"], contact["depth"], contact["curvature"], substeps=n)
        assert fix["contact_time"] == pytest.approx(contact["duration"], rel=TOL_DURATION)
    assert errors[50] <= 1e-7
    assert errors[200] <= TOL_VELOCITY
    assert errors[50] >= 10 * errors[200], errors  # N really changed the sub-step
    assert errors[1000] <= errors[200] + 1e-12, errors


# --- 2. energy and momentum in the paper's box -----------------------------


@LAMMPS
@pytest.mark.parametrize("dt", [0.01, 0.05])
def test_energy_and_momentum_identity_in_the_paper_box(tmp_path, dt):
    """400 spheres, K = 1e6, CI = 0.7, C_E = 0.05, dt = 0.01 and 0.05 (4.5 and 22 contact
    times; 0.05 is the exact preset's) over 50 time units: the total energy at the step ends
    to 1e-6, the walls' momentum identity to 1e-10; most contacts solved exactly, and at
    dt = 0.05 contacts of encounters that began within their step (drawn ahead)."""
    c_e, steps = 0.05, round(50 / dt)
    g = gravity_of(c_e)
    x, v = paper_state(seed=2)
    out = run_box(tmp_path, x, v, steps, round(0.1 / dt), ci=0.7, seed=21, g=g, dt=dt)
    fix, counts, walls, natoms, checks = (out[k] for k in ("fix", "counts", "walls", "natoms",
                                                            "checks"))
    hits = sum(walls[w]["hits"] for w in "ABCD")
    assert natoms == 400
    assert fix["contacts"] >= 500, fix
    assert counts[1] >= fix["contacts"] * 0.9 and counts[2] == 0  # no encounter began overlapped
    assert min(walls[w]["hits"] for w in "ABCD") > 0
    assert fix["wall_hits"] == hits  # every hit resolved by the fix, at its crossing time
    # a cluster of n atoms holds at most n (n - 1) / 2 contacts
    n = fix["largest_cluster"]
    assert n >= 2 and fix["clusters"] * n * (n - 1) / 2 >= fix["contacts"], fix
    # solved exactly: those inside a step with no other contact or wall in reach (most)
    assert 0.6 * fix["contacts"] <= fix["exact_contacts"] < fix["contacts"], fix
    if dt == 0.05:
        # an atom moved more than half the encounter shell (F - 1)(r_i + r_j) in a step: a
        # pair could have entered the vicinity and touched within one step (drawn ahead; at
        # v_rel >= 8 so rare in this gas that test_encounter_begun_and_touching_within_one_
        # step_is_drawn_ahead makes one)
        assert fix["safety"] > 0.5, fix
    assert_box_held(fix, checks)


@LAMMPS
@pytest.mark.parametrize("t_touch", [0.045, 0.0488], ids=["inside-the-step", "across-its-end"])
def test_encounter_begun_and_touching_within_one_step_is_drawn_ahead(tmp_path, t_touch):
    """dt = 0.05, a pair 0.85 apart (outside the vicinity 0.8) closing head-on at v_rel = 10
    (step safety 2 x 5 x 0.05 / 0.8 = 0.625): it enters the vicinity at t = 0.005 and touches
    at t_touch, within the first step. The fix draws its decision ahead; the pair style sees
    the encounter begin at the step end, interacting, not 'overlapped' also while the
    contact goes on across t = 0.05; the outgoing state equals the reference."""
    dt, steps, v_rel = 0.05, 4, 10.0
    gap0 = SIGMA + v_rel * t_touch  # centre distance at t = 0
    x = [[10.0 - gap0 / 2, 10.0, 0.0], [10.0 + gap0 / 2, 10.0, 0.0]]
    v = [[v_rel / 2, 0.0, 0.0], [-v_rel / 2, 0.0, 0.0]]
    assert 2 * 2 * RADIUS < gap0 < 2 * 2 * RADIUS + v_rel * dt
    x_ref, v_ref, contact = binary_final_state(x, v, steps * dt)
    data = write_data(tmp_path / "pair.data", np.array(x), np.array(v))
    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, dt=dt))
        lmp.commands_list(["compute epair all pair harmonic/stochastic", "variable epair equal c_epair",
                           "run 0"])
        e0 = lmp.get_thermo("etotal")
        lmp.command("run 1")
        loaded = lmp.extract_variable("epair")
        after_one = encounter_counts(lmp)
        lmp.command(f"run {steps - 1}")
        fix, counts = subcycle_counts(lmp), encounter_counts(lmp)
        x_end, v_end = atoms_by_id(lmp, "x")[:, :2], atoms_by_id(lmp, "v")[:, :2]
        e1 = lmp.get_thermo("etotal")
    assert tuple(after_one) == (1, 1, 0)  # begun at the first step end, interacting
    assert tuple(counts) == (1, 1, 0)
    assert fix["contacts"] == 1 and fix["drawn_ahead"] == 1
    across = t_touch + contact["duration"] > dt
    assert (loaded > 0) == across  # the spring is loaded at t = 0.05 only across its end
    # solved exactly also across the step end (stopped there on its orbit, continued from it)
    assert fix["exact_contacts"] == 1 and fix["substeps"] == 0
    assert relative_errors(v_end, v_ref).max() <= TOL_VELOCITY, (v_end, v_ref)
    np.testing.assert_allclose(x_end, x_ref, rtol=0, atol=TOL_VELOCITY)
    assert fix["contact_time"] == pytest.approx(contact["duration"], rel=TOL_DURATION)
    assert abs(e1 - e0) / e0 <= TOL_RK4


# --- 3. hard cases ---------------------------------------------------------



def compare_with_reference(out, ref, tol=10 * TOL_VELOCITY):
    """Trajectory, wall counts and contact numbers of a LAMMPS run against a ContactReference.

    tol: 1e-7 of the speed for a few successive contacts and wall hits in one cluster, each
    adding RK4's 2e-11 (a contact or hit taken at a sub-step boundary would add 1e-5)."""
    assert not ref.active  # every contact is over at the end
    speed = np.linalg.norm(ref.v, axis=1).max()
    np.testing.assert_allclose(out["v"], ref.v, rtol=0, atol=tol * speed)
    np.testing.assert_allclose(out["x"], ref.x, rtol=0, atol=tol * speed)
    fix = out["fix"]
    assert fix["contacts"] == ref.contacts
    assert fix["wall_hits"] == sum(ref.hits.values())
    for w in "ABCD":
        assert out["walls"][w]["hits"] == ref.hits[w], (w, out["walls"][w], ref.hits)
        assert out["walls"][w]["impulse"] == pytest.approx(ref.impulse[w], rel=tol, abs=1e-14)
    assert fix["contact_time"] == pytest.approx(ref.contact_time, rel=TOL_DURATION)
    check_depth(fix["deepest"], *ref.deepest)
    assert out["energy_error"] <= 10 * TOL_RK4, out["energy_error"]


@pytest.mark.lammps
@pytest.mark.stability
def test_three_bodies_in_contact_at_once_collinear(tmp_path):
    """Two spheres strike a resting one from both sides at the same moment: by symmetry the
    middle one never moves and each outer one bounces off it as off a fixed sphere."""
    x = [[9.1537, 10.0, 0.0], [10.0, 10.0, 0.0], [10.8463, 10.0, 0.0]]  # both touch at t = 0.4463
    v = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    ref = ContactReference(x, v).advance(0.6)
    assert ref.contacts == 2 and ref.most_active == 2
    # to the round-off of RK4 in box coordinates: omega ulp(10) sqrt(sub-steps) = 1e-10
    np.testing.assert_allclose(ref.v[:, 0], [-1.0, 0.0, 1.0], rtol=0, atol=1e-10)
    out = run_spheres(tmp_path, x, v, 60)
    assert out["fix"]["largest_cluster"] == 3  # the three were integrated together
    # the outer two come to 2 (r_i + r_j) = 0.8 at the moment they touch the middle one and
    # closer by their depths while in contact: an encounter of theirs (drawn to interact at
    # C_I = 1) begins and ends inside that step, besides the two of the contacts
    assert out["fix"]["passes"] == 1
    assert tuple(out["counts"][:2]) == (3, 3)
    compare_with_reference(out, ref)
    assert abs(out["v"][:, 0].sum()) <= 1e-12


@pytest.mark.lammps
@pytest.mark.stability
def test_three_bodies_in_contact_at_once_from_two_sides(tmp_path):
    """A resting sphere C struck by A (along x) and, 0.4 t_c later, by B (along y): B's contact
    begins while A's is on; the outcome has no symmetry to lean on."""
    centre = np.array([10.0, 10.0])
    t_a, t_b = 0.2043, 0.2043 + 0.4 * TC
    v_a, v_b = np.array([1.5, 0.05]), np.array([0.1, 1.2])
    u_a = np.array([math.cos(math.radians(190)), math.sin(math.radians(190))])
    u_b = np.array([math.cos(math.radians(260)), math.sin(math.radians(260))])
    a0 = centre + SIGMA * u_a - v_a * t_a
    b0 = centre + SIGMA * u_b - v_b * t_b
    x = [[*a0, 0.0], [*b0, 0.0], [*centre, 0.0]]
    v = [[*v_a, 0.0], [*v_b, 0.0], [0.0, 0.0, 0.0]]
    ref = ContactReference(x, v).advance(0.5)
    assert ref.most_active >= 2  # C was in contact with both at once
    out = run_spheres(tmp_path, x, v, 50)
    assert out["fix"]["largest_cluster"] == 3
    compare_with_reference(out, ref)
    p1 = MASS * out["v"].sum(axis=0)
    np.testing.assert_allclose(p1, MASS * np.array(v)[:, :2].sum(axis=0), rtol=0, atol=1e-12)


@pytest.mark.lammps
@pytest.mark.stability
def test_sphere_squeezed_against_a_wall(tmp_path):
    """A resting sphere 2e-4 from wall A struck towards it: it reaches the wall during the
    contact (wall and contact in one cluster) and is squeezed between the wall and the striker."""
    x = [[RADIUS + 2e-4, 10.0, 0.0], [1.3, 10.03, 0.0]]
    v = [[0.0, 0.0, 0.0], [-2.0, 0.0, 0.0]]
    ref = ContactReference(x, v).advance(0.5)
    assert ref.wall_hits_in_contact >= 1 and ref.hits["A"] >= 1
    out = run_spheres(tmp_path, x, v, 50)
    compare_with_reference(out, ref)
    # all the momentum the pair lost in x went into wall A
    p1 = MASS * out["v"].sum(axis=0)
    assert out["walls"]["A"]["impulse"] == pytest.approx(p1[0] - out["p0"][0], rel=1e-12)
    assert p1[1] == pytest.approx(out["p0"][1], abs=1e-13)


@pytest.mark.lammps
@pytest.mark.stability
def test_sphere_driven_into_a_corner(tmp_path):
    """A resting sphere just off the corner of walls A and C struck diagonally: it hits both
    walls during the contact."""
    x1 = np.array([RADIUS + 3e-4, RADIUS + 5e-4])
    x2 = np.array([1.1, 0.95])
    towards = (x1 - x2) / np.linalg.norm(x1 - x2)
    v2 = 2.0 * towards + 0.05 * np.array([-towards[1], towards[0]])
    x = [[*x1, 0.0], [*x2, 0.0]]
    v = [[0.0, 0.0, 0.0], [*v2, 0.0]]
    ref = ContactReference(x, v).advance(0.5)
    assert ref.hits["A"] >= 1 and ref.hits["C"] >= 1 and ref.wall_hits_in_contact >= 2
    out = run_spheres(tmp_path, x, v, 50)
    compare_with_reference(out, ref)
    p1 = MASS * out["v"].sum(axis=0)
    assert out["walls"]["A"]["impulse"] == pytest.approx(p1[0] - out["p0"][0], rel=1e-12)
    assert out["walls"]["C"]["impulse"] == pytest.approx(p1[1] - out["p0"][1], rel=1e-12)


@pytest.mark.lammps
@pytest.mark.stability
def test_head_on_at_ten_v0(tmp_path):
    """v_rel = 20 (10 times the design speed per atom): depth v_rel / omega = 0.0141 = 7% of r,
    duration t_c, velocities reversed; step safety 2 v dt / (min(F, 2 (F - 1)) 2 r) = 0.25."""
    x = [[8.0, 10.0, 0.0], [12.05, 10.0, 0.0]]  # contact at t = 0.1825, inside a step
    v = [[10.0, 0.0, 0.0], [-10.0, 0.0, 0.0]]
    x_ref, v_ref, contact = binary_final_state(x, v, 0.4)
    omega = math.sqrt(2 * K / MASS)
    assert contact["depth"] == pytest.approx(20.0 / omega, rel=1e-12)
    out = run_spheres(tmp_path, x, v, 40)
    fix = out["fix"]
    assert fix["contacts"] == 1 and tuple(out["counts"]) == (1, 1, 0)
    np.testing.assert_allclose(out["v"].sum(axis=0), [0.0, 0.0], rtol=0, atol=1e-12)  # momentum
    assert relative_errors(out["v"], v_ref).max() <= TOL_VELOCITY
    np.testing.assert_allclose(out["x"], x_ref, rtol=0, atol=TOL_VELOCITY)
    assert fix["contact_time"] == pytest.approx(TC, rel=TOL_DURATION)
    check_depth(fix["deepest"], contact["depth"], contact["curvature"])
    assert np.abs(out["samples"]["etotal"] - out["e0"]).max() / out["e0"] <= TOL_RK4
    # step safety (doc/fix_nve_subcycle.md): a cluster member's path is its largest speed plus
    # twice its largest velocity change in one sub-step, times dt; no atom is faster than 10
    # and a sub-step changes a velocity by at most K delta h / m
    low, high = safety_window(10.0, K * contact["depth"] / MASS)
    assert low <= fix["safety"] <= high, (fix["safety"], low, high)


@pytest.mark.lammps
@pytest.mark.stability
@pytest.mark.parametrize("impact", [1 - 1e-4, 1 - 1e-6, 1 + 1e-6, 1 + 1e-4])
def test_grazing_encounters(tmp_path, impact):
    """b just below 2r (a contact of 0.78 t_c and 0.18 t_c, depth 2e-5 and 4e-7) and just
    above (no contact: the exact free flight must not touch)."""
    x, v = pair_at_contact_geometry(impact, 0.2037)
    steps = 50
    x_ref, v_ref, contact = binary_final_state(x, v, steps * DT)
    out = run_spheres(tmp_path, x, v, steps)
    fix = out["fix"]
    assert tuple(out["counts"]) == (1, 1, 0)  # the encounter happened and was drawn to interact
    np.testing.assert_allclose(MASS * out["v"].sum(axis=0), MASS * np.asarray(v)[:, :2].sum(axis=0), rtol=0,
                               atol=1e-12)  # momentum
    if impact < 1:
        assert contact is not None and fix["contacts"] == 1
        assert relative_errors(out["v"], v_ref).max() <= TOL_VELOCITY
        np.testing.assert_allclose(out["x"], x_ref, rtol=0, atol=TOL_VELOCITY)
        assert fix["contact_time"] == pytest.approx(contact["duration"], rel=TOL_DURATION)
        check_depth(fix["deepest"], contact["depth"], contact["curvature"])
    else:
        assert contact is None
        assert fix["contacts"] == 0 and fix["deepest"] == 0.0
        np.testing.assert_array_equal(out["v"], np.asarray(v)[:, :2])
        np.testing.assert_allclose(out["x"], np.asarray(x)[:, :2] + np.asarray(v)[:, :2] * steps * DT, rtol=0,
                                   atol=1e-12)
        assert (out["samples"]["c_epair"] == 0).all()
    assert np.abs(out["samples"]["etotal"] - out["e0"]).max() / out["e0"] <= TOL_RK4


@pytest.mark.lammps
@pytest.mark.stability
def test_encounter_begun_overlapped_passes_through(tmp_path):
    """Two spheres placed 0.3 apart (overlapping), drawn to interact, pass through each other:
    no force, no contact resolved, counted in compute pair's vector [3], warned once."""
    x = [[10.0, 10.0, 0.0], [10.3, 10.0, 0.0]]
    v = [[0.5, 0.0, 0.0], [-0.5, 0.0, 0.0]]
    log = tmp_path / "log.lammps"
    data = write_data(tmp_path / "overlap.data", np.array(x), np.array(v))
    steps = 200
    with lammps_instance("-log", str(log)) as lmp:
        lmp.commands_list(subcycle_input(data))
        lmp.command("compute enc all pair harmonic/stochastic")
        e0, _ = start(lmp)
        s = sampled_run(lmp, tmp_path / "overlap.txt", steps, 1, ["etotal", "pe"])
        begun_overlapped = lmp.extract_compute("enc", 0, 1)[2]
        counts = encounter_counts(lmp)
        fix = subcycle_counts(lmp)
        x_end, v_end = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
        lmp.command("print done")
    assert tuple(counts) == (1, 1, 1) and begun_overlapped == 1
    assert x_end[0, 0] > x_end[1, 0] + SIGMA  # they came out on the other side
    assert fix["contacts"] == 0
    np.testing.assert_array_equal(v_end, np.array(v))
    np.testing.assert_allclose(x_end, np.array(x) + np.array(v) * steps * DT, rtol=0, atol=1e-12)
    assert (s["pe"] == 0).all()
    assert np.abs(s["etotal"] - e0).max() == 0.0
    assert log.read_text().count("began with the spheres already overlapping") == 1


@pytest.mark.lammps
@pytest.mark.stability
@pytest.mark.parametrize("c_e", [1.0, 10.0])
def test_strong_gravity(tmp_path, c_e):
    """The paper's box at C_E = 1 and 10 (m g L / v0^2 = 0.5 and 5), CI = 0.7, 20 time units:
    the gas falls on wall B; energy, identity and walls hold."""
    g, steps = gravity_of(c_e), 2000
    x, v = paper_state(seed=21)
    out = run_box(tmp_path, x, v, steps, 20, ci=0.7, seed=21, g=g)
    fix, counts, walls, x_end, natoms, checks = (
        out[k] for k in ("fix", "counts", "walls", "x_end", "natoms", "checks"))
    assert natoms == 400
    assert fix["contacts"] >= 200 and counts[2] == 0
    assert fix["wall_hits"] == sum(walls[w]["hits"] for w in "ABCD")
    # wall B carries the weight: I_B - I_A = N m g t - dPx, and the gas's momentum Px
    # fluctuates by about sqrt(N) m v0 = 20 (the weight is 200 and 2000)
    weight = 400 * MASS * g * steps * DT
    assert walls["B"]["impulse"] - walls["A"]["impulse"] > weight - 100
    if c_e == 10.0:
        assert (x_end[:, 0] > 10.0).mean() >= 0.65  # piled up against wall B
    assert_box_held(fix, checks)


@pytest.mark.lammps
@pytest.mark.stability
@pytest.mark.parametrize("nx", [10, 20])
def test_packing_fraction_one_half(tmp_path, nx):
    """100 (400) spheres on a 10 x 10 (20 x 20) grid in a box of side 5.013 (10.03): packing
    fraction 0.5, CI = 1, 2 time units: clusters of three or more, every hit and contact
    resolved; the atoms move about 0.03 per step (speeds about 3), so dt = 0.01 is safe."""
    side = math.sqrt(nx * nx * math.pi * RADIUS**2 / 0.5)
    g, steps = gravity_of(1.0), 200
    x, v = paper_state(seed=6, nx=nx, box=side)
    out = run_box(tmp_path, x, v, steps, 1, ci=1.0, seed=8, g=g, box=side)
    fix, counts, walls, natoms, checks = (out[k] for k in ("fix", "counts", "walls", "natoms",
                                                            "checks"))
    assert nx * nx * math.pi * RADIUS**2 / side**2 == pytest.approx(0.5, rel=1e-12)
    assert natoms == nx * nx
    assert fix["contacts"] >= 5 * nx * nx and counts[2] == 0, (fix, counts)
    assert fix["largest_cluster"] >= 3
    assert fix["wall_hits"] == sum(walls[w]["hits"] for w in "ABCD") > 0
    assert_box_held(fix, checks)


@pytest.mark.lammps
@pytest.mark.stability
@pytest.mark.parametrize("walls_first", [True, False], ids=["walls-first", "walls-after"])
def test_single_sphere_flies_the_exact_parabola(tmp_path, walls_first):
    """N = 1, no pair style, g = 0.25 along x over 100 time units: the path is the parabola with
    its reflections at the exact times (event-driven reference), energy to 1e-12."""
    g, steps, every = gravity_of(10.0), 10000, 10
    x, v = [[15.0, 15.0, 0.0]], [[-3.0, 0.7, 0.0]]
    data = write_data(tmp_path / "one.data", np.array(x), np.array(v))
    columns = ["x[1]", "y[1]", "vx[1]", "vy[1]", "etotal"]
    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, g=g, pair=False, walls_first=walls_first))
        e0, _ = start(lmp)
        s = sampled_run(lmp, tmp_path / "one.txt", steps, every, columns)
        fix = subcycle_counts(lmp)
        walls = wall_data(lmp)
    ref = ContactReference(x, v, g=g)
    path = []
    for step in s["step"]:
        ref.advance(step * DT)
        path.append([*ref.x[0], *ref.v[0]])
    path = np.array(path)
    assert min(ref.hits.values()) >= 2  # the reference reaches all four walls
    for w in "ABCD":
        assert walls[w]["hits"] == ref.hits[w], (w, walls[w], ref.hits)
        assert walls[w]["impulse"] == pytest.approx(ref.impulse[w], rel=1e-12)
    assert fix["wall_hits"] == sum(ref.hits.values()) and fix["contacts"] == 0
    # the momentum identity, for one atom
    t = steps * DT
    rx = (walls["B"]["impulse"] - walls["A"]["impulse"]) - (MASS * g * t - MASS * (s["vx[1]"][-1] - v[0][0]))
    ry = (walls["D"]["impulse"] - walls["C"]["impulse"]) + MASS * (s["vy[1]"][-1] - v[0][1])
    assert abs(rx) <= 1e-12 * (walls["A"]["impulse"] + walls["B"]["impulse"]), rx
    assert abs(ry) <= 1e-12 * (walls["C"]["impulse"] + walls["D"]["impulse"]), ry
    np.testing.assert_allclose(np.column_stack([s["x[1]"], s["y[1]"]]), path[:, :2], rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.column_stack([s["vx[1]"], s["vy[1]"]]), path[:, 2:], rtol=0, atol=1e-10)
    assert np.abs(s["etotal"] - e0).max() / abs(e0) <= 1e-12


@pytest.mark.lammps
@pytest.mark.stability
@pytest.mark.parametrize("radius, ci", [(0.5, 1.0), (1.0, 0.5)])
def test_three_dimensional_box_six_walls(tmp_path, radius, ci):
    """216 spheres of r = 0.5 (CI = 1) and r = 1 (CI = 0.5; volume fraction 0.014 and 0.11) in a
    cube of side 20 with six walls, C_E = 1, 10 time units: the identity on each axis to 1e-10,
    the energy to 1e-6, every face hit, contacts resolved. (At r = 1 and CI = 1 an atom has more
    than the 16 interacting encounters the fix allows: see the test of that limit.)"""
    nx, box = 6, 20.0
    c = (np.arange(nx) + 0.5) * box / nx
    gx, gy, gz = np.meshgrid(c, c, c, indexing="ij")
    x = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    v = np.random.default_rng(3).choice([-1.0, 1.0], size=x.shape)
    n, g, steps = len(x), gravity_of(1.0), 1000
    data = write_data(tmp_path / "cube.data", x, v, box=box, dimension=3, radius=radius)
    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, ci=ci, seed=77, g=g, walls=WALLS_3D, dimension=3))
        e0, p0 = start(lmp)
        lmp.command(f"run {steps}")
        e1 = lmp.get_thermo("etotal")
        x1 = atoms_by_id(lmp, "x")
        p1 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        values = fix_vector(lmp, "walls", 18).reshape(6, 3)
        fix = subcycle_counts(lmp)
        counts = encounter_counts(lmp)
    impulse, hits = values[:, 0], values[:, 1]
    assert fix["contacts"] >= (100 if radius == 1.0 else 20) and counts[2] == 0, fix
    assert hits.min() >= 5 and fix["wall_hits"] == hits.sum()
    lhs = impulse[1::2] - impulse[0::2]
    rhs = np.array([n * MASS * g * steps * DT, 0.0, 0.0]) - (p1 - p0)
    assert np.max(np.abs(lhs - rhs) / (impulse[1::2] + impulse[0::2])) <= 1e-10
    assert x1.min() >= radius - 1e-12 and x1.max() <= box - radius + 1e-12
    assert abs(e1 - e0) / abs(e0) <= 1e-6
    assert 0 < fix["safety"] < 1


# --- 4. MPI and restarts ---------------------------------------------------

MPI_COUNTS_PRINT = (
    'print "' + " ".join(f"$(f_integrate[{i}]:%.17g)" for i in range(1, 12))
    + " $(f_HARMONIC_STOCHASTIC_ENCOUNTERS[1]) $(f_HARMONIC_STOCHASTIC_ENCOUNTERS[2])"
    " $(f_HARMONIC_STOCHASTIC_ENCOUNTERS[3]) "
    + " ".join(f"$(f_walls[{i}]:%.17g)" for i in range(1, 13))
    + " $(f_integrate[12]:%.17g) $(f_integrate[13]:%.17g)"
    + '" file counts.txt screen no'
)


@pytest.mark.lammps
@pytest.mark.mpi
@pytest.mark.parametrize("dt, ci", [(0.01, 0.7), (0.05, 0.7), (0.05, 1.0)])
def test_one_two_and_four_ranks_agree(tmp_path, dt, ci):
    """The paper's box, CI = 0.7 and 1, C_E = 1, 3 time units on 1, 2 (cut at x = 10) and 4
    ranks (2 x 2), dt = 0.01 and 0.05 (the exact preset's, with its skin of 7 r; at CI = 1
    clusters grow past 16 atoms and their spans are halved, the ghosts' positions sent
    between the halves): identical contact, hit and encounter counts, trajectories to 1e-10.
    (Encounters drawn ahead across ranks: test_encounter_drawn_ahead_across_two_ranks.)"""
    x, v = paper_state(seed=12)
    data = write_data(tmp_path / "box.data", x, v)
    grids = {1: "1 1 1", 2: "2 1 1", 4: "2 2 1"}
    # at dt = 0.05 the workflow's skin, 7 r: ghost atoms out to 2 (0.8 + 1.4) = 4.4, which
    # covers the clusters of a long step (doc/fix_nve_subcycle.md, MPI)
    skin = [] if dt == 0.01 else ["neighbor 1.4 bin"]
    # four ranks share two cores here: let MPICH's busy wait yield (numbers unchanged)
    runs = run_on_ranks(tmp_path, grids, lambda ranks: [
        f"processors {grids[ranks]}", *subcycle_input(data, ci=ci, seed=2024, g=gravity_of(1.0), dt=dt),
        *skin, f"run {round(3 / dt)}", MPI_COUNTS_PRINT,
        "write_dump all custom final.dump id x y vx vy modify sort id format float %.17g"],
        timeout=300, extra_env={"MPIR_CVAR_ENABLE_HEAVY_YIELD": "1"})
    results = {}
    for ranks, (run_dir, proc) in runs.items():
        assert f"{grids[ranks].replace(' ', ' by ')} MPI processor grid" in proc.stdout
        results[ranks] = (np.loadtxt(run_dir / "counts.txt"), read_sorted_dump(run_dir / "final.dump"))
    counts1, dump1 = results[1]
    assert counts1[0] >= 200 and counts1[4] >= 50  # contacts and wall hits resolved
    assert counts1[8] >= 0.5 * counts1[0]  # most of them solved exactly
    assert (counts1[10] > 0) == (ci == 1.0), counts1[10]  # spans split
    for ranks in (2, 4):
        counts, dump = results[ranks]
        # the fix's counts (contacts, sub-steps, clusters, largest cluster, wall hits, exact
        # contacts, drawn ahead), the pair's encounters, the walls' hits
        same = [0, 1, 2, 3, 4, 8, 9, 10, 11, 12, 13] + [15 + 3 * w for w in range(4)]
        np.testing.assert_array_equal(counts[same], counts1[same], err_msg=f"{ranks} ranks")
        np.testing.assert_allclose(counts[[5, 6, 7]], counts1[[5, 6, 7]], rtol=1e-10, err_msg=f"{ranks} ranks")
        np.testing.assert_allclose(counts[[14 + 3 * w for w in range(4)]], counts1[[14 + 3 * w for w in range(4)]],
                                   rtol=1e-12)
        np.testing.assert_array_equal(dump[:, 0], dump1[:, 0])
        np.testing.assert_allclose(dump[:, 1:], dump1[:, 1:], rtol=0, atol=1e-10, err_msg=f"{ranks} ranks")


@pytest.mark.lammps
@pytest.mark.mpi
@pytest.mark.parametrize("t_touch", [0.045, 0.0488], ids=["inside-the-step", "across-its-end"])
def test_encounter_drawn_ahead_across_two_ranks(tmp_path, t_touch):
    """The pair of test_encounter_begun_and_touching_within_one_step_is_drawn_ahead, centred on
    x = 10, where 2 ranks (2 x 1) cut the box: each rank draws the decision ahead for the pair
    of its own atom and its ghost; the same counts and end state as on one rank."""
    dt, v_rel = 0.05, 10.0
    gap0 = SIGMA + v_rel * t_touch
    x = np.array([[10.0 - gap0 / 2, 10.0, 0.0], [10.0 + gap0 / 2, 10.0, 0.0]])
    v = np.array([[v_rel / 2, 0.0, 0.0], [-v_rel / 2, 0.0, 0.0]])
    data = write_data(tmp_path / "pair.data", x, v)
    # the workflow's skin of 7 r: ghost atoms out to 4.4 (the cluster's deviation bound
    # at v = 5 and dt = 0.05 needs 2.55, more than the 2.2 of a skin of 0.3)
    runs = run_on_ranks(tmp_path, (1, 2), lambda ranks: [
        f"processors {ranks} 1 1", *subcycle_input(data, dt=dt), "neighbor 1.4 bin", "run 4",
        MPI_COUNTS_PRINT, "write_dump all custom final.dump id x y vx vy modify sort id format float %.17g"],
        extra_env={"MPIR_CVAR_ENABLE_HEAVY_YIELD": "1"})
    results = {ranks: (np.loadtxt(run_dir / "counts.txt"), read_sorted_dump(run_dir / "final.dump"))
               for ranks, (run_dir, _proc) in runs.items()}
    (counts1, dump1), (counts2, dump2) = results[1], results[2]
    assert counts1[0] == 1 and counts1[9] == 1  # one contact, of an encounter drawn ahead
    assert tuple(counts1[11:14]) == (1, 1, 0)  # begun, interacting, not overlapped
    np.testing.assert_array_equal(counts2, counts1)
    np.testing.assert_array_equal(dump2, dump1)


RESTART_MODEL = ["thermo_modify norm no", "compute_modify thermo_temp extra/dof 0", f"pair_coeff * * {K!r}", WALLS_2D,
                 f"fix gravity all gravity {gravity_of(0.05)!r} vector 1 0 0", "fix_modify gravity energy yes",
                 "fix integrate all nve/subcycle", "fix flat all enforce2d"]


@pytest.mark.lammps
@pytest.mark.mpi
def test_clusters_too_wide_for_the_ghosts_halve_the_span_alike_on_one_and_two_ranks(tmp_path):
    """At C_I = 1 and dt = 0.05 chains of contacts reach farther than the default ghost
    cutoff 2 (cutoff + skin) = 4.4 covers; such a span is halved, by a rule of the clusters
    alone (diameter + 2 r_max + T_i + T_max against the ghost cutoff), so that one rank
    halves it too. The paper's box at C_E = 0.05, 30 time units on 1 and 2 ranks: both
    complete, with spans halved and identical counts (before the rule, 2 ranks stopped
    with the ghost-cutoff ERROR)."""
    x, v = paper_state(seed=12)
    data = write_data(tmp_path / "box.data", x, v)
    runs = run_on_ranks(tmp_path, (1, 2), lambda ranks: [
        f"processors {ranks} 1 1", *subcycle_input(data, ci=1.0, seed=5, g=gravity_of(0.05), dt=0.05),
        "neighbor 1.4 bin", "run 600", MPI_COUNTS_PRINT],
        timeout=300, extra_env={"MPIR_CVAR_ENABLE_HEAVY_YIELD": "1"})
    results = {ranks: np.loadtxt(run_dir / "counts.txt") for ranks, (run_dir, _proc) in runs.items()}
    one, two = results[1], results[2]
    assert one[0] >= 1000 and one[10] > 0, one  # contacts resolved, spans halved
    same = [0, 1, 2, 3, 4, 8, 9, 10, 11, 12, 13]
    np.testing.assert_array_equal(two[same], one[same])


def frames_of_dump(path: Path) -> list[np.ndarray]:
    """Every frame of a text dump (columns id x y; read_dump, atoms sorted by id)."""
    dump = read_dump(path, dt=1.0)
    assert dump.columns == ("id", "x", "y"), dump.columns
    return list(dump.values)


@pytest.mark.lammps
@pytest.mark.mpi
@pytest.mark.parametrize("ranks", [1, 2])
def test_pair_style_sees_every_pair_inside_the_vicinity_at_every_step(tmp_path, ranks):
    """Under fix nve/subcycle the pair style finds its pairs in a cell list of each step
    instead of a neighbor list. The paper's box at C_E = 1, dt = 0.05 (the exact preset's
    step and skin), 4 time units on 1 and 2 ranks (ghost pairs across the cut): the
    encounters it begins, less those fix nve/subcycle found begun and ended within a step
    or ended and begun anew within one (its vector [12] and [13]), equal those counted
    from the positions of every step end, pairs inside the vicinity 2 (r_i + r_j) at step 0
    plus the pairs that enter it at each later step."""
    x, v = paper_state(seed=7)
    data = write_data(tmp_path / "box.data", x, v)
    steps = 80
    text = "\n".join([
        *(["processors 2 1 1"] if ranks == 2 else []),
        *subcycle_input(data, ci=0.7, seed=99, g=gravity_of(1.0), dt=0.05), "neighbor 1.4 bin",
        "dump steps all custom 1 steps.dump id x y", "dump_modify steps sort id format float %.17g",
        f"run {steps}", MPI_COUNTS_PRINT])
    proc = run_lmp(text, tmp_path, ranks=ranks, timeout=300, extra_env={"MPIR_CVAR_ENABLE_HEAVY_YIELD": "1"})
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    counts = np.loadtxt(tmp_path / "counts.txt")
    frames = frames_of_dump(tmp_path / "steps.dump")
    assert len(frames) == steps + 1
    begun, before = 0, set()
    for frame in frames:
        inside = set(cKDTree(frame[:, 1:3]).query_pairs(2 * SIGMA))
        begun += len(inside - before)
        before = inside
    assert counts[0] >= 50  # contacts resolved: the encounters moved the gas
    assert begun >= 500
    within = counts[26] + counts[27]
    assert within >= 1  # encounters within a step happened, and were told apart
    assert counts[11] - within == begun, (counts[11], within, begun)

@pytest.mark.lammps
@pytest.mark.parametrize("in_progress", [True, False], ids=["contact-in-progress", "no-contact-at-split"])
def test_run_split_by_restart_equals_the_uninterrupted_run(tmp_path, in_progress):
    """300 steps of the paper's box (CI = 0.7, C_E = 0.05) in one run, and split by
    write_restart / read_restart at a step where a contact is (or no contact is) in progress."""
    x, v = paper_state(seed=13)
    data = write_data(tmp_path / "box.data", x, v)
    restart = tmp_path / "split.restart"
    total = 300

    def state(lmp):
        return atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v"), encounter_counts(lmp), wall_data(lmp)

    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, ci=0.7, seed=2024, g=gravity_of(0.05)))
        lmp.command("compute epair all pair harmonic/stochastic")
        s = sampled_run(lmp, tmp_path / "whole.txt", total, 1, ["c_epair"])
        whole, whole_fix = state(lmp), subcycle_counts(lmp)
    window = (s["step"] >= 100) & (s["step"] <= 250)
    candidates = s["step"][window & ((s["c_epair"] > 0) if in_progress else (s["c_epair"] == 0))]
    assert len(candidates) > 0, "no such step in the window"
    split = int(candidates[0])

    with lammps_instance() as lmp:
        lmp.commands_list(subcycle_input(data, ci=0.7, seed=2024, g=gravity_of(0.05)))
        lmp.commands_list([f"run {split}", f"write_restart {restart}"])
        first_fix = subcycle_counts(lmp)
        overlapping = cKDTree(atoms_by_id(lmp, "x")[:, :2]).query_pairs(SIGMA)
    with lammps_instance() as lmp:
        lmp.commands_list([f"read_restart {restart}", "neighbor 0.3 bin", "neigh_modify every 1 delay 0 check yes"])
        lmp.commands_list([*RESTART_MODEL, f"run {total - split}"])
        parts, parts_fix = state(lmp), subcycle_counts(lmp)

    # the split: a spring is loaded there (an interacting pair overlaps), or none is
    loaded = s["c_epair"][s["step"] == split][0]
    assert (loaded > 0 and len(overlapping) > 0) if in_progress else loaded == 0
    assert whole_fix["contacts"] >= 20 and parts[2][2] == 0  # no encounter in progress lost, begun anew
    np.testing.assert_array_equal(whole[2], parts[2])
    np.testing.assert_allclose(parts[0], whole[0], rtol=0, atol=1e-10)
    np.testing.assert_allclose(parts[1], whole[1], rtol=0, atol=1e-10)
    for w in "ABCD":
        assert whole[3][w]["hits"] == parts[3][w]["hits"] and whole[3][w]["hits"] > 0
        assert parts[3][w]["impulse"] == pytest.approx(whole[3][w]["impulse"], rel=1e-12)
    # the fix's counts either go on from the restart file or start again at the split; a contact
    # in progress at the split is counted once either way
    for key in ("contacts", "wall_hits"):
        assert parts_fix[key] in (whole_fix[key], whole_fix[key] - first_fix[key]), (key, whole_fix, first_fix,
                                                                                      parts_fix)


# --- 5. misuse is a LAMMPS ERROR naming the problem ------------------------


def error_of(commands):
    with lammps_instance() as lmp:
        with pytest.raises(Exception) as caught:
            lmp.commands_list(commands)
        return str(caught.value)


def runs(commands):
    with lammps_instance() as lmp:
        lmp.commands_list(commands)
        return subcycle_counts(lmp)


@pytest.fixture
def pair_data(tmp_path):
    x = np.array([[5.0, 10.0, 0.0], [15.0, 10.0, 0.0]])
    v = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    return write_data(tmp_path / "two.data", x, v)


def check_misuse(base, misuse, *patterns):
    """`base` runs; `misuse` applied to it is a LAMMPS ERROR whose message matches every pattern."""
    runs([*base, "run 5"])
    text = error_of([*misuse(base), "run 5"])
    assert text.startswith("ERROR"), text
    for pattern in patterns:
        assert re.search(pattern, text, re.IGNORECASE), (pattern, text)
    return text


@pytest.mark.lammps
@pytest.mark.parametrize("other", ["nve", "nve/sphere", "nve/limit 0.01"])
def test_another_integrator_is_refused(pair_data, other):
    base = subcycle_input(pair_data)
    # the message names the other fix and what is wrong with it
    check_misuse(base, lambda b: [*b, f"fix extra all {other}"], r"\bextra\b", r"integrat")


@pytest.mark.lammps
@pytest.mark.parametrize("pair", [("lj/cut 1.0", "1.0 0.3"), ("zero 1.0", "")])
def test_another_pair_style_is_refused(pair_data, pair):
    style, coeffs = pair
    base = subcycle_input(pair_data)

    def misuse(b):
        lines = [line for line in b if not line.startswith(("pair_style", "pair_coeff"))]
        at = lines.index(WALLS_2D)
        return [*lines[:at], f"pair_style {style}", f"pair_coeff * * {coeffs}".strip(), *lines[at:]]

    check_misuse(base, misuse, r"harmonic/stochastic", re.escape(style.split()[0]))


@pytest.mark.lammps
@pytest.mark.parametrize("colliding", [False, True], ids=["one-moving", "head-on-pair"])
def test_step_too_large_for_the_encounter_detection(tmp_path, colliding):
    """vicinity 3, r = 0.2, the fastest atom at v = 1, no force: 2 v dt / (min(F, 2 (F - 1))
    (r_i + r_j)) = dt / 0.6. One atom moving: runs at dt = 0.588 (ratio 0.98 exactly, vector [8]).
    Two atoms at +-1 colliding head-on (a cluster; its contact, inside step 3, solved exactly,
    whose path bound is the pair's share of the relative speed): runs at dt = 0.57 (0.95 to
    0.98). Both stop at dt = 0.612 (1.02)."""
    if colliding:
        x = np.array([[5.0, 10.0, 0.0], [8.3, 10.0, 0.0]])  # contact at t = 1.45, inside step 3
        v = np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]])
        dt = 0.57
    else:
        x = np.array([[5.0, 10.0, 0.0], [15.0, 10.0, 0.0]])
        v = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
        dt = 0.588
    data = write_data(tmp_path / "two.data", x, v)
    fix = runs([*subcycle_input(data, dt=dt, vicinity=3.0), "run 8"])
    assert fix["contacts"] == (1 if colliding else 0)
    if colliding:
        depth = 2.0 / math.sqrt(2 * K / MASS)  # v_rel / omega
        low, high = safety_window(1.0, K * depth / MASS, dt=dt, vicinity=3.0)
        assert low <= fix["safety"] <= high < 1, (fix["safety"], low, high)
    else:
        assert fix["safety"] == pytest.approx(0.98, rel=1e-12)
    text = error_of([*subcycle_input(data, dt=0.612, vicinity=3.0), "run 5"])
    assert text.startswith("ERROR"), text
    assert re.search(r"time ?step", text, re.IGNORECASE) and re.search(r"encounter", text, re.IGNORECASE), text


@pytest.mark.lammps
def test_step_becoming_too_large_during_a_run_stops_it(tmp_path):
    """An atom falling from rest under g = 1 at dt = 0.1: the ratio 2.5 (v dt + g dt^2 / 2)
    passes 1 at v = 3.95, about step 40; the first 30 steps run."""
    x = np.array([[2.0, 10.0, 0.0]])
    v = np.zeros((1, 3))
    data = write_data(tmp_path / "one.data", x, v)
    base = subcycle_input(data, dt=0.1, g=1.0, walls=None)
    fix = runs([*base, "run 30"])
    assert 0.5 < fix["safety"] < 1
    text = error_of([*base, "run 60"])
    assert text.startswith("ERROR"), text
    assert re.search(r"time ?step", text, re.IGNORECASE) and re.search(r"encounter", text, re.IGNORECASE), text


@pytest.mark.lammps
def test_more_interacting_encounters_than_the_fix_holds_is_refused(tmp_path):
    """doc/fix_nve_subcycle.md: at most 16 interacting encounters per atom. A 5 x 5 grid at rest,
    spacing 0.5, vicinity 5 (encounters up to 2.0 apart), CI = 1: the middle atom has 24; with
    vicinity 1.5 (up to 0.6) it has 4 and the run goes on."""
    c = 10.0 + 0.5 * np.arange(-2, 3)
    gx, gy = np.meshgrid(c, c, indexing="ij")
    x = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(25)])
    data = write_data(tmp_path / "grid.data", x, np.zeros_like(x))
    fix = runs([*subcycle_input(data, vicinity=1.5), "run 5"])
    assert fix["contacts"] == 0
    text = error_of([*subcycle_input(data, vicinity=5.0), "run 5"])
    assert text.startswith("ERROR"), text
    assert re.search(r"interacting encounters", text) and re.search(r"\b16\b", text), text


@pytest.mark.lammps
def test_atom_style_without_radius_is_refused():
    text = error_of(
        [
            "units lj",
            "dimension 2",
            "atom_style atomic",
            "boundary f f p",
            "region box block 0 10 0 10 -0.5 0.5",
            "create_box 1 box",
            "create_atoms 1 single 5 5 0",
            "mass 1 1.0",
            "comm_modify cutoff 0.5",
            "fix integrate all nve/subcycle",
            "fix flat all enforce2d",
            "run 5",
        ]
    )
    assert text.startswith("ERROR"), text
    assert re.search(r"radius|atom.style sphere", text, re.IGNORECASE), text


@pytest.mark.lammps
@pytest.mark.parametrize("setting", ["every 2", "delay 2", "check no", "every 1 delay 0 check no"])
def test_neighbor_settings_other_than_every_1_delay_0_check_yes_are_refused(pair_data, setting):
    base = subcycle_input(pair_data)
    check_misuse(base, lambda b: [*b, f"neigh_modify {setting}"], r"neigh_modify every 1 delay 0 check yes")


@pytest.mark.lammps
@pytest.mark.parametrize("args, word", [("substeps 0", "substeps"), ("substeps -5", "substeps"),
                                        ("substeps", "substeps"), ("substeps 2.5", "2.5"), ("bogus 3", "bogus")])
def test_bad_fix_arguments_are_refused(pair_data, args, word):
    base = subcycle_input(pair_data)
    check_misuse(base, lambda b: [line if line != "fix integrate all nve/subcycle" else f"{line} {args}" for line in b],
                 re.escape(word))
