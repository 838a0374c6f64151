"""Exact count of the entries into the vicinity of spheres in free flight, event-driven.

The reference of tests/test_encounter_count.py: spheres that do not interact (C_I = 0),
under uniform gravity g, reflected specularly where their surface reaches a wall of the
box [0, L]^D (the centre at r or L - r). Each coordinate of a centre moves on its
parabola x + v t + g_d t^2 / 2 between its own wall hits, found as roots of quadratics
(the cancellation-safe form), so a sphere's path is known exactly at any time. Two
spheres feel the same g: between the wall hits of either, their relative motion is a
straight line p + u s, and the pair enters the vicinity |p + u s| < V = F (r_i + r_j)
at the smaller root of |p + u s|^2 = V^2 where that root lies in the interval.

An encounter begins at every entry, and at t = 0 for every pair already inside (the pair
style begins those at the setup of the run): `exact_count` is their number.
`step_end_count` is what a count that looks only at the step ends k dt finds: the pairs
inside at t = 0 plus, at each step end, those inside that were not inside at the step end
before. No mock: plain geometry, independent of the plugin's code.
"""

from __future__ import annotations

import math

import numpy as np


def _first_hit(x: float, v: float, a: float, lo: float, hi: float) -> tuple[float, float]:
    """(time, plane) of the first crossing of lo downwards or hi upwards by x + v s + a s^2 / 2."""
    best = (math.inf, math.nan)
    for plane, sign in ((lo, -1.0), (hi, 1.0)):
        # gap = sign (plane - x(s)) >= 0 inside; it reaches 0 while decreasing
        c, b, q = sign * (plane - x), -sign * v, -sign * a / 2
        roots = []
        if q == 0.0:
            if b < 0.0:
                roots = [-c / b]
        else:
            disc = b * b - 4.0 * q * c
            if disc >= 0.0:
                big = -0.5 * (b + math.copysign(math.sqrt(disc), b))
                roots = [big / q] + ([c / big] if big != 0.0 else [])
        for s in roots:
            if s >= 0.0 and b + 2.0 * q * s < 0.0 and s < best[0]:
                best = (s, plane)
    return best


class FreePaths:
    """The paths of n spheres over [0, t_end]: per sphere and coordinate, the states
    (t_k, x_k, v_k) just after each wall hit (k = 0 the start)."""

    def __init__(self, x, v, radius, g, box: float, t_end: float):
        x = np.asarray(x, float)
        v = np.asarray(v, float)
        self.n, self.dim = x.shape
        self.radius = np.broadcast_to(np.asarray(radius, float), (self.n,)).copy()
        self.g = np.asarray(g, float)
        self.t_end = t_end
        self.pieces = []  # [sphere][dim] -> (times, xs, vs) arrays
        for i in range(self.n):
            per_dim = []
            lo, hi = self.radius[i], box - self.radius[i]
            for d in range(self.dim):
                a = self.g[d]
                t, xd, vd = 0.0, x[i, d], v[i, d]
                times, xs, vs = [t], [xd], [vd]
                while True:
                    s, plane = _first_hit(xd, vd, a, lo, hi)
                    if t + s > t_end:
                        break
                    t += s
                    xd, vd = plane, -(vd + a * s)
                    times.append(t)
                    xs.append(xd)
                    vs.append(vd)
                per_dim.append((np.array(times), np.array(xs), np.array(vs)))
            self.pieces.append(per_dim)

    def hits(self) -> int:
        """Wall hits of all spheres over [0, t_end]."""
        return sum(len(times) - 1 for per_dim in self.pieces for times, _, _ in per_dim)

    def state(self, i: int, t: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity of sphere i at time t."""
        pos, vel = np.empty(self.dim), np.empty(self.dim)
        for d, (times, xs, vs) in enumerate(self.pieces[i]):
            k = int(np.searchsorted(times, t, side="right")) - 1
            s = t - times[k]
            pos[d] = xs[k] + (vs[k] + 0.5 * self.g[d] * s) * s
            vel[d] = vs[k] + self.g[d] * s
        return pos, vel

    def positions(self, t: float) -> np.ndarray:
        """All positions at time t, (n, dim)."""
        return np.array([self.state(i, t)[0] for i in range(self.n)])

    def breaks(self, i: int) -> np.ndarray:
        return np.concatenate([times[1:] for times, _, _ in self.pieces[i]])


def exact_count(paths: FreePaths, vicinity: float = 2.0) -> int:
    """Encounters begun over [0, t_end]: pairs inside at t = 0 plus every entry after."""
    count = 0
    for i in range(paths.n):
        bi = paths.breaks(i)
        for j in range(i + 1, paths.n):
            V = vicinity * (paths.radius[i] + paths.radius[j])
            times = np.unique(np.concatenate([[0.0], bi, paths.breaks(j), [paths.t_end]]))
            xi, _ = paths.state(i, 0.0)
            xj, _ = paths.state(j, 0.0)
            p = xi - xj
            count += int(p @ p < V * V)
            for ta, tb in zip(times[:-1], times[1:]):
                xi, vi = paths.state(i, ta)
                xj, vj = paths.state(j, ta)
                p, u = xi - xj, vi - vj
                a, b, c = u @ u, p @ u, p @ p - V * V
                if not (b < 0.0 and c > 0.0):  # not approaching from outside
                    continue
                disc = b * b - a * c
                if disc <= 0.0:
                    continue
                s = c / (-b + math.sqrt(disc))  # the smaller root
                if s <= tb - ta:
                    count += 1
    return count


def step_end_count(paths: FreePaths, dt: float, steps: int, vicinity: float = 2.0) -> int:
    """Encounters a count at the step ends k dt only would find (see the module docstring)."""
    reach = vicinity * (paths.radius[:, None] + paths.radius[None, :])
    upper = np.triu(np.ones((paths.n, paths.n), bool), 1)
    before = None
    count = 0
    for k in range(steps + 1):
        x = paths.positions(k * dt)
        d = x[:, None, :] - x[None, :, :]
        inside = ((d**2).sum(axis=2) < reach**2) & upper
        count += int(inside.sum() if before is None else (inside & ~before).sum())
        before = inside
    return count
