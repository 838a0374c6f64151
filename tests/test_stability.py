"""Hard cases stay numerically stable (the plugin's part).

Each case asserts energy and momentum bounds, that no atom is lost or leaves
the box, and that the hard event really happened (the penetration reached, the
contacts counted, the wall hit). Atoms lost are an ERROR in LAMMPS by default
(`thermo_modify lost error`), so a lost atom fails the run itself.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from plugin_support import (
    MASS,
    RADIUS,
    atoms_by_id,
    box_commands,
    contact_time,
    encounter_counts,
    encounter_interacts,
    gravity_of,
    lammps_instance,
    paper_state,
    stiffness,
    wall_data,
    write_data,
)

pytestmark = [pytest.mark.lammps, pytest.mark.stability]

WALLS_2D = "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE"


# dt = t_c / 50 resolves a contact with omega dt = pi / 50; inside a contact the
# energy of velocity Verlet swings by about (omega dt)^2 / 4 of the contact's
# energy, and returns when the contact ends
IN_CONTACT_BOUND = (math.pi / 50) ** 2


class Recorder:
    """Advance a LAMMPS instance in chunks, keeping the extremes the tests need."""

    def __init__(self, lmp, box, radius=RADIUS):
        self.lmp = lmp
        self.box = box
        self.radius = radius
        lmp.commands_list(
            [
                "compute most_contacts all reduce max f_HARMONIC_STOCHASTIC_ENCOUNTERS",
                "run 0",
            ]
        )
        self.e0 = lmp.get_thermo("etotal")
        self.p0 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        self.energy_error = 0.0  # at samples with no contact in progress
        self.energy_error_in_contact = 0.0  # velocity Verlet's O((omega dt)^2) swing
        self.most_contacts = 0.0
        self.outside = 0.0

    def run(self, steps, chunk):
        done = 0
        while done < steps:
            n = min(chunk, steps - done)
            self.lmp.command(f"run {n} pre no post no")
            done += n
            error = abs(self.lmp.get_thermo("etotal") - self.e0) / abs(self.e0)
            contacts = self.lmp.extract_compute("most_contacts", 0, 0)
            if contacts > 0:
                self.energy_error_in_contact = max(self.energy_error_in_contact, error)
            else:
                self.energy_error = max(self.energy_error, error)
            self.most_contacts = max(self.most_contacts, contacts)
            x = atoms_by_id(self.lmp, "x")
            dims = 2 if np.all(x[:, 2] == 0.0) else 3
            below = (self.radius - x[:, :dims]).max()
            above = (x[:, :dims] - (self.box - self.radius)).max()
            self.outside = max(self.outside, below, above)


def small_system(tmp_path, x, v, box, dt, pair="harmonic/stochastic 1.0 3", k=None, radius=RADIUS, walls=True):
    data = write_data(tmp_path / "sys.data", np.asarray(x, float), np.asarray(v, float), radius=radius, box=box)
    commands = box_commands(data, dt, skin=0.1)
    commands += [f"pair_style {pair}", f"pair_coeff * * {k or stiffness()!r}"]
    commands += ["fix integrate all nve", "fix flat all enforce2d"]
    if walls:
        commands.append(WALLS_2D)
    return commands


def test_head_on_at_ten_v0_stays_within_the_design_penetration(tmp_path):
    """K chosen for delta_max at v_rel = 20 v0: deepest overlap about delta_max, never 1.5x."""
    speed = 10.0
    delta_max = RADIUS / 100
    k = MASS * (2 * speed) ** 2 / (2 * delta_max**2)
    dt = contact_time(k) / 50
    x = [[9.0, 10.0, 0.0], [11.0, 10.0, 0.0]]
    v = [[speed, 0.0, 0.0], [-speed, 0.0, 0.0]]
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, dt, k=k))
        lmp.command("variable overlap equal 0.4-(x[2]-x[1])")
        rec = Recorder(lmp, 20.0)
        deepest = 0.0
        steps = int(0.2 / dt)
        for _ in range(steps // 10):
            lmp.command("run 10 pre no post no")
            deepest = max(deepest, lmp.extract_variable("overlap"))
        rec.run(10, 10)
        v_end = atoms_by_id(lmp, "v")
        counts = encounter_counts(lmp)
    assert counts[1] == 1 and counts[2] == 0
    assert 0.9 * delta_max <= deepest <= 1.5 * delta_max, deepest
    assert rec.energy_error <= 1e-4
    np.testing.assert_allclose(v_end[:, 0], [-speed, speed], rtol=1e-4)


def test_sphere_squeezed_between_wall_and_sphere(tmp_path):
    """A resting sphere next to wall A is struck towards it: two contacts at once, no escape."""
    k = stiffness()
    dt = contact_time(k) / 50
    x = [[RADIUS + 0.01, 10.0, 0.0], [1.5, 10.0, 0.0]]
    v = [[0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, dt, k=k))
        rec = Recorder(lmp, 20.0)
        rec.run(int(1.5 / dt), 50)
        walls = wall_data(lmp)
        p1 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        counts = encounter_counts(lmp)
    assert walls["A"]["hits"] >= 1 and counts[1] >= 1
    assert rec.most_contacts == 1
    assert rec.outside <= 1e-12
    assert rec.energy_error <= 1e-4
    assert rec.energy_error_in_contact <= IN_CONTACT_BOUND
    # all the momentum the pair lost went into wall A
    assert walls["A"]["impulse"] == pytest.approx(p1[0] - rec.p0[0], rel=1e-9)


def test_three_bodies_in_contact_at_once(tmp_path):
    """Two spheres strike a resting one from both sides at the same moment: they bounce back."""
    k = stiffness()
    dt = contact_time(k) / 50
    x = [[9.2, 10.0, 0.0], [10.0, 10.0, 0.0], [10.8, 10.0, 0.0]]
    v = [[1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, dt, k=k))
        rec = Recorder(lmp, 20.0)
        rec.run(int(0.5 / dt), 20)
        v_end = atoms_by_id(lmp, "v")
        counts = encounter_counts(lmp)
    assert rec.most_contacts == 2  # the middle sphere touched both at once
    assert counts[1] >= 2
    assert rec.energy_error <= 1e-4
    assert rec.energy_error_in_contact <= IN_CONTACT_BOUND
    # by symmetry the middle sphere never moves and each outer one meets a fixed sphere
    np.testing.assert_allclose(v_end[:, 0], [-1.0, 0.0, 1.0], atol=1e-4)
    assert abs(v_end[:, 0].sum()) <= 1e-12


@pytest.mark.parametrize("impact, touches", [(0.399, True), (0.401, False)])
def test_grazing_encounters(tmp_path, impact, touches):
    """Impact parameter just below and just above the contact distance 2r = 0.4."""
    k = stiffness()
    dt = contact_time(k) / 50
    x = [[9.0, 10.0, 0.0], [11.0, 10.0 + impact, 0.0]]
    v = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, dt, k=k))
        rec = Recorder(lmp, 20.0)
        rec.run(int(1.5 / dt), 20)
        v_end = atoms_by_id(lmp, "v")
        counts = encounter_counts(lmp)
    assert counts[1] == 1 and counts[2] == 0  # the encounter happened
    assert rec.energy_error <= 1e-5
    assert rec.energy_error_in_contact <= IN_CONTACT_BOUND
    np.testing.assert_allclose(v_end.sum(axis=0), [0.0, 0.0, 0.0], atol=1e-12)
    if touches:
        assert rec.most_contacts == 1
        assert abs(v_end[0, 1]) > 1e-6  # deflected, however slightly
    else:
        assert rec.most_contacts == 0
        np.testing.assert_array_equal(v_end[:, 1], [0.0, 0.0])


def test_passing_pair_struck_by_a_third_sphere(tmp_path):
    """A and B overlap and pass through each other while C strikes B."""
    ci = 0.9
    # all three encounters begin at step 0: pick the seed with (A, B) passing, (B, C) interacting
    seed = next(
        s for s in range(1, 1000) if not encounter_interacts(s, 1, 2, 0, ci) and encounter_interacts(s, 2, 3, 0, ci)
    )
    k = stiffness()
    dt = contact_time(k) / 50
    x = [[10.0, 10.0, 0.0], [10.05, 10.0, 0.0], [10.75, 10.0, 0.0]]
    v = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, dt, pair=f"harmonic/stochastic {ci} {seed}", k=k))
        rec = Recorder(lmp, 20.0)
        rec.run(int(1.0 / dt), 100)
        x_end, v_end = atoms_by_id(lmp, "x"), atoms_by_id(lmp, "v")
        counts = encounter_counts(lmp)
    assert counts[0] == 3 and counts[2] == 0
    # A was never touched; B took C's velocity and passed through A; C stopped
    np.testing.assert_array_equal(v_end[0], [0.0, 0.0, 0.0])
    np.testing.assert_array_equal(x_end[0], x[0])
    np.testing.assert_allclose(v_end[:, 0], [0.0, -1.0, 0.0], atol=1e-4)
    assert x_end[1, 0] < x_end[0, 0] - 2 * RADIUS  # B is out on the other side of A
    assert rec.energy_error <= 1e-4
    assert rec.energy_error_in_contact <= IN_CONTACT_BOUND


def test_decisions_follow_the_documented_rule(tmp_path):
    """900 encounters begun at step 0: each decided as hash(SEED, IDs, step) < CI twice."""
    ci, seed, n = 0.6, 4242, 30
    xs, vs = [], []
    for a in range(n):
        for b in range(n):
            # pairs 3 apart, partners 0.39 apart: overlapping when their encounter begins
            xs += [[1.0 + 3 * a, 1.0 + 3 * b, 0.0], [1.39 + 3 * a, 1.0 + 3 * b, 0.0]]
            vs += [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    expected = sum(encounter_interacts(seed, 2 * p + 1, 2 * p + 2, 0, ci) for p in range(n * n))
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, xs, vs, 3.0 * n, 1e-5, pair=f"harmonic/stochastic {ci} {seed}"))
        lmp.command("run 0")
        counts = encounter_counts(lmp)
        v_end = atoms_by_id(lmp, "v")
    assert counts[0] == n * n
    assert counts[1] == expected and counts[2] == expected  # all began overlapped
    assert 0.25 * n * n < expected < 0.47 * n * n  # CI^2 = 0.36
    np.testing.assert_array_equal(v_end, 0.0)  # overlapped encounters get no force


def test_encounter_begun_overlapped_is_counted_warned_once_and_gets_no_force(tmp_path):
    """A timestep so large that a fast pair jumps from outside the vicinity into deep overlap."""
    x = [[9.55, 10.0, 0.0], [10.45, 10.0, 0.0]]  # 0.9 apart, vicinity 0.8
    v = [[5.0, 0.0, 0.0], [-5.0, 0.0, 0.0]]  # 0.8 closer per step at dt = 0.08
    log = tmp_path / "log.lammps"
    with lammps_instance("-log", str(log)) as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, 0.08, pair="harmonic/stochastic 1.0 3"))
        lmp.commands_list(["run 1", "run 1"])
        counts = encounter_counts(lmp)
        v_end = atoms_by_id(lmp, "v")
        lmp.command("print done")
    text = log.read_text()
    assert tuple(counts) == (1, 1, 1)
    np.testing.assert_array_equal(v_end[:, 0], [5.0, -5.0])
    assert text.count("began with the spheres already overlapping") == 1


def paper_box_case(tmp_path, c_e, ci, steps, dt, seed=21, nx=20, radius=RADIUS, chunk=2000):
    x, v = paper_state(seed=seed, nx=nx)
    data = write_data(tmp_path / "box.data", x, v, radius=radius)
    g = gravity_of(c_e)
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, dt, skin=0.1))
        lines = []
        if ci > 0:
            lines += [f"pair_style harmonic/stochastic {ci} {seed}", f"pair_coeff * * {stiffness()!r}"]
        # C_I = 0: no pair style at all, as the workflow renders it
        lines += ["fix integrate all nve", WALLS_2D, "fix flat all enforce2d"]
        if g > 0:
            lines += [f"fix gravity all gravity {g!r} vector 1 0 0", "fix_modify gravity energy yes"]
        lmp.commands_list(lines)
        rec = Recorder(lmp, 20.0, radius=radius) if ci > 0 else None
        if rec is None:
            lmp.command("run 0")
            e0 = lmp.get_thermo("etotal")
            p0 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
            worst = 0.0
            for _ in range(steps // chunk):
                lmp.command(f"run {chunk} pre no post no")
                worst = max(worst, abs(lmp.get_thermo("etotal") - e0) / abs(e0))
            out = {"energy_error": worst, "p0": p0, "most_contacts": 0.0, "outside": None}
        else:
            rec.run(steps, chunk)
            out = {"energy_error": rec.energy_error, "p0": rec.p0, "most_contacts": rec.most_contacts}
            out["energy_error_in_contact"] = rec.energy_error_in_contact
            out["outside"] = rec.outside
            out["counts"] = encounter_counts(lmp)
        out.update(walls=wall_data(lmp), x=atoms_by_id(lmp, "x"), v=atoms_by_id(lmp, "v"), natoms=lmp.get_natoms())
        out["t"] = steps * dt
        out["n"] = nx * nx
        out["g"] = g
        return out


def momentum_residuals(out):
    p1 = MASS * out["v"].sum(axis=0)
    w = out["walls"]
    rx = (w["B"]["impulse"] - w["A"]["impulse"]) - (out["n"] * MASS * out["g"] * out["t"] - (p1[0] - out["p0"][0]))
    ry = (w["D"]["impulse"] - w["C"]["impulse"]) + (p1[1] - out["p0"][1])
    return abs(rx) / (w["A"]["impulse"] + w["B"]["impulse"]), abs(ry) / (w["C"]["impulse"] + w["D"]["impulse"])


@pytest.mark.parametrize("c_e", [1.0, 10.0])
def test_strong_gravity_piles_the_gas_at_wall_b(tmp_path, c_e):
    """C_E = 1 and 10 over 20 time units at dt = t_c / 22: nothing leaves the box."""
    dt = 1e-4
    out = paper_box_case(tmp_path, c_e=c_e, ci=0.7, steps=200000, dt=dt, chunk=20000)
    assert out["natoms"] == 400
    assert out["outside"] <= 1e-9
    assert out["counts"][1] >= 1000
    walls = out["walls"]
    weight = out["n"] * MASS * out["g"] * out["t"]
    # by t = 20 wall B carries the gas's weight (the momentum identity's N m g t)
    assert walls["B"]["impulse"] - walls["A"]["impulse"] > 0.9 * weight
    if c_e == 10.0:
        # m g L / v0^2 = 5: the gas is piled up against wall B
        assert (out["x"][:, 0] > 10.0).mean() >= 0.65
    assert max(momentum_residuals(out)) <= 1e-9
    # thousands of contacts at omega dt = pi / 22: bounded by the method's order
    omega_dt = math.sqrt(2 * stiffness() / MASS) * dt
    assert max(out["energy_error"], out["energy_error_in_contact"]) <= omega_dt**2 / 4


def test_dense_box_packing_fraction_one_half(tmp_path):
    """1600 spheres of r = 0.2 in the 20 x 20 box (packing fraction 0.503), CI = 1."""
    out = paper_box_case(tmp_path, c_e=0.05, ci=1.0, steps=20000, dt=2e-5, nx=40, chunk=1000)
    packing = out["n"] * math.pi * RADIUS**2 / 20.0**2
    assert packing == pytest.approx(0.503, abs=0.001)
    assert out["natoms"] == 1600
    assert out["counts"][0] == out["counts"][1] >= 3000  # every encounter interacts at CI = 1
    assert out["most_contacts"] >= 2
    assert out["outside"] <= 1e-9
    assert max(momentum_residuals(out)) <= 1e-9
    # the dense gas always has contacts in progress: bound by the method's order
    assert max(out["energy_error"], out["energy_error_in_contact"]) <= IN_CONTACT_BOUND


def test_single_particle_bounces_under_gravity(tmp_path):
    x = [[15.0, 15.0, 0.0]]
    v = [[1.0, 0.7, 0.0]]
    g = gravity_of(0.05)
    with lammps_instance() as lmp:
        lmp.commands_list(small_system(tmp_path, x, v, 20.0, 2e-4))
        lmp.commands_list([f"fix gravity all gravity {g!r} vector 1 0 0", "fix_modify gravity energy yes"])
        # thermo's ke comes from the temperature, which has no degree of freedom left for N = 1
        lmp.command("compute_modify thermo_temp extra/dof 0")
        rec = Recorder(lmp, 20.0)
        rec.run(200000, 10000)
        walls = wall_data(lmp)
        counts = encounter_counts(lmp)
    assert counts[0] == 0
    assert min(walls[w]["hits"] for w in "ABCD") >= 1
    assert rec.outside <= 1e-12
    assert rec.energy_error <= 1e-6


def test_three_dimensional_box_six_walls(tmp_path):
    nx, box = 6, 20.0
    spacing = box / nx
    c = (np.arange(nx) + 0.5) * spacing
    gx, gy, gz = np.meshgrid(c, c, c, indexing="ij")
    x = np.column_stack([gx.ravel(), gy.ravel(), gz.ravel()])
    rng = np.random.default_rng(3)
    v = rng.choice([-1.0, 1.0], size=x.shape)
    n = len(x)
    g = gravity_of(0.05)
    data = write_data(tmp_path / "box3d.data", x, v, box=box, dimension=3)
    dt, steps = 1e-4, 40000
    with lammps_instance() as lmp:
        lmp.commands_list(box_commands(data, dt, dimension=3, skin=0.1))
        lmp.commands_list(
            [
                "pair_style harmonic/stochastic 1.0 77 vicinity 10",  # a wide vicinity: many encounters
                f"pair_coeff * * {1e4!r}",
                "fix integrate all nve",
                "fix walls all wall/impulse xlo EDGE xhi EDGE ylo EDGE yhi EDGE zlo EDGE zhi EDGE",
                f"fix gravity all gravity {g!r} vector 1 0 0",
                "fix_modify gravity energy yes",
                "run 0",
            ]
        )
        e0 = lmp.get_thermo("etotal")
        p0 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        lmp.command(f"run {steps}")
        e1 = lmp.get_thermo("etotal")
        p1 = MASS * atoms_by_id(lmp, "v").sum(axis=0)
        values = np.array([lmp.extract_fix("walls", 0, 1, i) for i in range(18)]).reshape(6, 3)
        counts = encounter_counts(lmp)
    t = steps * dt
    impulse, hits, pressure = values[:, 0], values[:, 1], values[:, 2]
    assert counts[1] >= 20
    assert hits.min() >= 5  # every one of the six faces was hit
    np.testing.assert_allclose(pressure, impulse / (box * box * t), rtol=1e-12)
    lhs = np.array([impulse[1] - impulse[0], impulse[3] - impulse[2], impulse[5] - impulse[4]])
    rhs = np.array([n * MASS * g * t, 0.0, 0.0]) - (p1 - p0)
    scale = impulse.reshape(3, 2).sum(axis=1)
    assert np.max(np.abs(lhs - rhs) / scale) <= 1e-9
    assert abs(e1 - e0) / e0 <= 1e-4


def test_long_run_without_collisions_keeps_the_papers_energy_bound(tmp_path):
    """C_I = 0, C_E = 0.05: free flight and walls only; the paper reports at most 5e-6."""
    out = paper_box_case(tmp_path, c_e=0.05, ci=0.0, steps=200000, dt=1e-4, chunk=20000)
    assert sum(out["walls"][w]["hits"] for w in "ABCD") >= 800  # each sphere bounced twice
    assert out["energy_error"] <= 5e-6
    assert max(momentum_residuals(out)) <= 1e-9
