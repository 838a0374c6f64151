"""The event-driven reference of a few spheres in contact, in Python (no LAMMPS).

Shared by tests/test_subcycle.py (contacts, walls, gravity against fix nve/subcycle) and
tests/test_encounter_count.py (the same loop with the stochastic model's encounters, in a
subclass that adds its events through :meth:`ContactReference.free_event` and
:meth:`ContactReference.after_substep`). Plain geometry and RK4, independent of the
plugin's code.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.optimize import brentq

from plugin_support import MASS, RADIUS, contact_time

K = 1.0e6  # the paper's stiffness, delta_max = r / 100 at v_rel = 2 sqrt(2) v0
BOX = 20.0
FACES_2D = (("A", 0, True), ("B", 0, False), ("C", 1, True), ("D", 1, False))
FACES_3D = FACES_2D + (("E", 2, True), ("F", 2, False))


def _root(fun, h):
    return brentq(fun, 0.0, h, xtol=1e-30, rtol=8.9e-16, maxiter=200)


def _crossing(fun, h):
    """Where fun changes sign in [0, h]; 0 if it has already (two events at one time, round-off)."""
    f0, f1 = fun(0.0), fun(h)
    if f0 == 0.0 or (f0 > 0) == (f1 > 0):
        return 0.0
    return _root(fun, h)



class ContactReference:
    """A few spheres with walls and uniform gravity, event-driven.

    Between events every atom flies its exact parabola (the relative motion of
    a pair is then linear: entries are roots of a quadratic, wall hits of a
    parabola). While a pair is in contact all atoms are advanced by RK4 in steps
    of t_c / n_sub (exact for the free ones, whose paths are quadratic) and any
    entry, exit or wall hit inside a step is located by root finding on the
    step's length; so are the turning points (deepest penetrations).
    """

    def __init__(self, x, v, radius=RADIUS, k=K, mass=MASS, g=0.0, box=BOX, faces=FACES_2D, n_sub=2000):
        self.dim = 3 if faces is FACES_3D else 2
        self.x = np.array(x, float)[:, : self.dim].copy()
        self.v = np.array(v, float)[:, : self.dim].copy()
        n = len(self.x)
        self.radius = np.broadcast_to(np.asarray(radius, float), (n,)).copy()
        self.k, self.mass = k, mass
        self.g = np.zeros(self.dim)
        self.g[0] = g
        self.faces = [(name, axis, lower, 0.0 if lower else box) for name, axis, lower in faces]
        self.impulse = {name: 0.0 for name, *_ in self.faces}
        self.hits = {name: 0 for name, *_ in self.faces}
        self.pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
        self.active: dict[tuple[int, int], float] = {}
        self.h = contact_time(k, mass) / n_sub
        self.t = 0.0
        self.contacts = 0
        self.contact_time = 0.0
        self.turning: list[tuple[float, float]] = []  # (depth, radial acceleration)
        self.wall_hits_in_contact = 0
        self.most_active = 0

    # -- state functions
    def sigma(self, pair):
        return self.radius[pair[0]] + self.radius[pair[1]]

    def accelerations(self, x):
        a = np.tile(self.g, (len(x), 1))
        for i, j in self.active:
            d = x[i] - x[j]
            dist = math.sqrt(d @ d)
            f = self.k * (self.radius[i] + self.radius[j] - dist) / dist * d / self.mass
            a[i] += f
            a[j] -= f
        return a

    def rk4(self, s):
        x, v = self.x, self.v
        k1x, k1v = v, self.accelerations(x)
        k2x, k2v = v + s / 2 * k1v, self.accelerations(x + s / 2 * k1x)
        k3x, k3v = v + s / 2 * k2v, self.accelerations(x + s / 2 * k2x)
        k4x, k4v = v + s * k3v, self.accelerations(x + s * k3x)
        return x + s / 6 * (k1x + 2 * k2x + 2 * k3x + k4x), v + s / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)

    def wall_gap(self, x, i, face):
        """> 0 while atom i is inside face's limit (c + r for a lower face, c - r for an upper)."""
        _, axis, lower, coord = face
        return x[i, axis] - (coord + self.radius[i]) if lower else (coord - self.radius[i]) - x[i, axis]

    def energy(self):
        e = 0.5 * self.mass * float((self.v**2).sum()) - self.mass * float((self.x @ self.g).sum())
        for pair in self.active:
            d = self.x[pair[0]] - self.x[pair[1]]
            e += 0.5 * self.k * (self.sigma(pair) - math.sqrt(d @ d)) ** 2
        return e

    # -- events
    def hit(self, i, face):
        name, axis, _, _ = face
        vn = self.v[i, axis]
        self.v[i, axis] = -vn
        self.impulse[name] += 2 * self.mass * abs(vn)
        self.hits[name] += 1
        if any(i in pair for pair in self.active):
            self.wall_hits_in_contact += 1

    def enter(self, pair):
        self.active[pair] = self.t
        self.contacts += 1
        self.most_active = max(self.most_active, len(self.active))

    def leave(self, pair):
        self.contact_time += self.t - self.active.pop(pair)

    def free_events(self):
        """Earliest event of the free flight: (time from now, kind, what)."""
        best = (math.inf, None, None)
        for pair in self.pairs:
            d = self.x[pair[0]] - self.x[pair[1]]
            u = self.v[pair[0]] - self.v[pair[1]]
            a, b, c = u @ u, d @ u, d @ d - self.sigma(pair) ** 2
            if c < -1e-12:
                raise RuntimeError(f"reference: pair {pair} overlaps outside a contact")
            disc = b * b - a * c
            if b < 0 and disc > 0:
                s = max(c / (-b + math.sqrt(disc)), 0.0)
                best = min(best, (s, "enter", pair), key=lambda e: e[0])
        for i in range(len(self.x)):
            for face in self.faces:
                _, axis, lower, _ = face
                sign = 1.0 if lower else -1.0
                q0 = self.wall_gap(self.x, i, face)
                q1, q2 = sign * self.v[i, axis], sign * self.g[axis] / 2
                if q2 == 0.0:
                    roots = [-q0 / q1] if q1 < 0 else []
                else:
                    disc = q1 * q1 - 4 * q2 * q0
                    if disc < 0:
                        continue
                    t = -0.5 * (q1 + math.copysign(math.sqrt(disc), q1))
                    roots = [t / q2] + ([q0 / t] if t != 0 else [])
                for s in roots:
                    if s > -1e-12 and q1 + 2 * q2 * s < 0:  # crossing into the wall
                        best = min(best, (max(s, 0.0), "wall", (i, face)), key=lambda e: e[0])
        return best

    def step_events(self, s, xn, vn):
        """Events inside an RK4 step of length s ending in (xn, vn): [(time, kind, what)]."""
        found = []
        for pair in self.pairs:
            i, j = pair
            dist = math.sqrt((xn[i] - xn[j]) @ (xn[i] - xn[j]))
            sigma = self.sigma(pair)
            if (pair in self.active) == (dist >= sigma):

                def gap(t, i=i, j=j, sigma=sigma):
                    x, _ = self.rk4(t)
                    return math.sqrt((x[i] - x[j]) @ (x[i] - x[j])) - sigma

                found.append((_crossing(gap, s), "leave" if pair in self.active else "enter", pair))
        for i in range(len(xn)):
            for face in self.faces:
                if self.wall_gap(xn, i, face) < 0:
                    found.append((_crossing(lambda t, i=i, face=face: self.wall_gap(self.rk4(t)[0], i, face), s),
                                  "wall", (i, face)))
        return found

    def record_turning_points(self, s, xn, vn):
        for i, j in self.active:
            if (self.x[i] - self.x[j]) @ (self.v[i] - self.v[j]) < 0 <= (xn[i] - xn[j]) @ (vn[i] - vn[j]):

                def radial(t, i=i, j=j):
                    x, v = self.rk4(t)
                    return (x[i] - x[j]) @ (v[i] - v[j])

                x, v = self.rk4(_root(radial, s))
                d, u = x[i] - x[j], v[i] - v[j]
                dist = math.sqrt(d @ d)
                a = self.accelerations(x)
                self.turning.append((self.sigma((i, j)) - dist, (d @ (a[i] - a[j]) + u @ u) / dist))

    def apply(self, kind, what):
        if kind == "enter":
            self.enter(what)
        elif kind == "leave":
            self.leave(what)
        else:
            self.hit(*what)

    def free_event(self, kind, what):
        """An event reached in free flight (a subclass may add kinds of its own)."""
        self.apply(kind, what)

    def after_substep(self, s, xn, vn):
        """Called with each RK4 sub-step (length s, ending in xn, vn) before it is taken."""
        self.record_turning_points(s, xn, vn)

    def advance(self, t_end):
        """Free flight between events, RK4 sub-steps while a pair is in contact, to t_end."""
        while self.t < t_end:
            if not self.active:
                s, kind, what = self.free_events()
                if self.t + s >= t_end:
                    s, kind = t_end - self.t, None
                self.x += self.v * s + 0.5 * self.g * s * s
                self.v += self.g * s
                self.t = t_end if kind is None else self.t + s
                if kind:
                    self.free_event(kind, what)
                continue
            s = min(self.h, t_end - self.t)
            xn, vn = self.rk4(s)
            events = self.step_events(s, xn, vn)
            kind = what = None
            if events:
                s, kind, what = min(events, key=lambda e: e[0])
                xn, vn = self.rk4(s)
            self.after_substep(s, xn, vn)
            self.x, self.v = xn, vn
            self.t += s
            if kind:
                self.apply(kind, what)
        return self

    @property
    def deepest(self):
        """(depth, radial acceleration) of the deepest turning point."""
        return max(self.turning) if self.turning else (0.0, 0.0)
