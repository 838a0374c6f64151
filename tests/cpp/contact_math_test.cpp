// Checks of src_fix/contact_math (pure functions, no LAMMPS) against closed
// forms: roots of quadratics and polynomials with known roots, the orbit
// quadrature against arcsin (head-on) and against a fine Simpson rule, the
// head-on contact against the harmonic half-period, and the conservation laws
// of an oblique contact. Prints one line per check and "passed N of M";
// exits 1 if any failed. Built and run by tests/test_contact_math.py.

#include "contact_math.h"

#include <cmath>
#include <cstdio>
#include <initializer_list>

using namespace contact_math;

static int checks = 0, failed = 0;

static void check(const char *what, double got, double want, double tol)
{
  checks++;
  const double err = std::isinf(want) ? (got == want ? 0.0 : INFINITY) : fabs(got - want);
  const bool ok = err <= tol;
  if (!ok) failed++;
  printf("%s %-48s got %.17g want %.17g |err| %.3g tol %.3g\n", ok ? "ok  " : "FAIL", what, got,
         want, err, tol);
}

static double cross2(const double *a, const double *b) { return a[0] * b[1] - a[1] * b[0]; }

int main()
{
  // a wall gap c + b s + q s^2: roots 0.5 (descending) and 1 (rising again)
  check("first_descent: descending root", first_descent(1.0, -3.0, 2.0, 10.0), 0.5, 0.0);
  check("first_descent: root beyond T", first_descent(1.0, -3.0, 2.0, 0.4), INFINITY, 0.0);
  // free fall from height 2 at g = 1: sqrt(2 h / g) = 2
  check("first_descent: free fall", first_descent(2.0, 0.0, -0.5, 10.0), 2.0, 1e-15);
  check("first_descent: moving away", first_descent(1.0, 1.0, 0.0, 10.0), INFINITY, 0.0);

  // |p + u s| = 1 from p = (2, 0.6), u = (-1, 0): x = 0.8 at s = 1.2
  {
    const double p[3] = {2.0, 0.6, 0.0}, u[3] = {-1.0, 0.0, 0.0}, away[3] = {1.0, 0.0, 0.0};
    check("contact_entry: line meets circle", contact_entry(p, u, 1.0, 10.0), 1.2, 4e-16);
    check("contact_entry: receding", contact_entry(p, away, 1.0, 10.0), INFINITY, 0.0);
  }

  const double R = 0.4, omega2 = 4.0e6, omega = sqrt(omega2);
  // head-on quadrature: g = omega^2 delta (2 - s^2), time(s) = (2 / omega) asin(s / sqrt 2)
  {
    Orbit o;
    o.l = 0.0;
    o.omega2 = omega2;
    o.delta = 1e-3;
    o.rmin = R - o.delta;
    for (double s : {0.3, 0.7, 1.0}) {
      double time, angle;
      orbit_integrals(o, s, time, angle);
      check("orbit_integrals: head-on time = arcsin", time, 2.0 / omega * asin(s / sqrt(2.0)),
            1e-14 * time);
      check("orbit_integrals: head-on angle = 0", angle, 0.0, 0.0);
    }
  }
  // oblique: the same integrals by Simpson's rule on 20000 intervals
  {
    const double l = 0.3 * R * 2.0, vr2 = 4.0;
    Orbit o;
    o.l = l;
    o.omega2 = omega2;
    if (!orbit_depth(R, vr2, l * l, omega2, sqrt(vr2 / omega2), o.delta)) failed++;
    o.rmin = R - o.delta;
    // the depth's equation delta (A + omega^2 delta / 2) = vr^2 / 2
    const double c = l * l / (2.0 * R * R), rm = R - o.delta;
    const double F = o.delta * (c * (2.0 * R - o.delta) / (rm * rm) + 0.5 * omega2 * o.delta);
    check("orbit_depth: root of its equation", F, 0.5 * vr2, 1e-14);
    // energy: at r_min the radial speed is zero
    check("orbit_depth: energy at the apsis", 0.5 * (vr2 + l * l / (R * R)),
          0.5 * l * l / (o.rmin * o.rmin) + 0.5 * omega2 * o.delta * o.delta, 1e-13);
    const int n = 20000;
    double ts = 0.0, as = 0.0;
    for (int k = 0; k <= n; k++) {
      const double s = (double) k / n, r = o.rmin + o.delta * s * s;
      const double g = l * l * (r + o.rmin) / (o.rmin * o.rmin * r * r) +
          omega2 * o.delta * (2.0 - s * s);
      const double w = (k == 0 || k == n) ? 1.0 : (k % 2 ? 4.0 : 2.0);
      ts += w / sqrt(g);
      as += w * l / (r * r) / sqrt(g);
    }
    ts *= 2.0 * sqrt(o.delta) / (3.0 * n);
    as *= 2.0 * sqrt(o.delta) / (3.0 * n);
    double time, angle;
    orbit_integrals(o, 1.0, time, angle);
    check("orbit_integrals: oblique time = Simpson", time, ts, 1e-13 * ts);
    check("orbit_integrals: oblique angle = Simpson", angle, as, 1e-13 * as);
  }

  // head-on contact at speed v: a half period pi / omega, depth v / omega
  {
    const double v = 2.0, p[3] = {R, 0.0, 0.0}, u[3] = {-v, 0.0, 0.0};
    double pout[3] = {0, 0, 0}, uout[3] = {0, 0, 0}, duration = 0.0, depth = 0.0;
    if (!exact_contact<2>(p, u, R, omega2, pout, uout, duration, depth)) failed++;
    check("exact_contact: head-on duration = pi / omega", duration, M_PI / omega,
          1e-14 * duration);
    check("exact_contact: head-on depth = v / omega", depth, v / omega, 1e-15 * depth);
    check("exact_contact: head-on exit velocity", uout[0], v, 1e-13);
    // mid-contact, t after the entry: r = R - (v / omega) sin(omega t),
    // dr/dt = -v cos(omega t); the apsis at pi / (2 omega)
    const double t = 0.3 * M_PI / omega;
    const double ps[3] = {R - v / omega * sin(omega * t), 0.0, 0.0};
    const double us[3] = {-v * cos(omega * t), 0.0, 0.0};
    Orbit o;
    double sigma = 0.0;
    if (!orbit_from_state<2>(ps, us, R, omega2, o, sigma)) failed++;
    check("orbit_from_state: head-on sigma", sigma, t - 0.5 * M_PI / omega, 1e-12 / omega);
    check("orbit_from_state: head-on half time", o.half_time, 0.5 * M_PI / omega,
          1e-14 / omega);
    const double later = 0.45 * M_PI / omega;    // 0.75 of the contact from the entry
    double pl[3] = {0, 0, 0}, ul[3] = {0, 0, 0};
    orbit_state<2>(o, sigma + later, pl, ul);
    check("orbit_state: head-on position", pl[0], R - v / omega * sin(omega * (t + later)),
          1e-13 * R);
    check("orbit_state: head-on velocity", ul[0], -v * cos(omega * (t + later)), 1e-12 * v);
  }

  // an oblique contact in 2D keeps the energy and the angular momentum, exits
  // at the contact distance with its radial speed reversed
  {
    const double p[3] = {R * 0.8, R * 0.6, 0.0}, u[3] = {-1.5, -0.2, 0.0};
    double pout[3] = {0, 0, 0}, uout[3] = {0, 0, 0}, duration = 0.0, depth = 0.0;
    if (!exact_contact<2>(p, u, R, omega2, pout, uout, duration, depth)) failed++;
    const double e0 = u[0] * u[0] + u[1] * u[1], e1 = uout[0] * uout[0] + uout[1] * uout[1];
    check("exact_contact: oblique energy", e1, e0, 1e-14 * e0);
    check("exact_contact: oblique angular momentum", cross2(pout, uout), cross2(p, u), 1e-15);
    check("exact_contact: oblique exit distance", sqrt(pout[0] * pout[0] + pout[1] * pout[1]),
          R, 1e-15);
    const double vr_in = (p[0] * u[0] + p[1] * u[1]) / R;
    const double vr_out = (pout[0] * uout[0] + pout[1] * uout[1]) / R;
    check("exact_contact: oblique radial speed reversed", vr_out, -vr_in, 1e-13);
    // the orbit through the entry state: its half time is half the duration
    Orbit o;
    double sigma = 0.0;
    const double inside[3] = {p[0] * (1.0 - 1e-9), p[1] * (1.0 - 1e-9), 0.0};
    if (!orbit_from_state<2>(inside, u, R, omega2, o, sigma)) failed++;
    check("orbit_from_state: oblique half time", 2.0 * o.half_time, duration, 1e-11 * duration);
  }

  // (s - 0.1)(s - 0.35)(s - 0.8)(s + 2)(s - 1.5): three roots in (0, 1)
  {
    double c[7] = {1.0, 0, 0, 0, 0, 0, 0};
    int n = 0;
    for (double r : {0.1, 0.35, 0.8, -2.0, 1.5}) {
      // multiply by (s - r)
      for (int k = n + 1; k >= 0; k--) c[k] = (k > 0 ? c[k - 1] : 0.0) - r * c[k];
      n++;
    }
    double roots[6];
    const int found = poly_roots(c, 5, 0.0, 1.0, roots);
    check("poly_roots: how many in (0, 1)", found, 3, 0.0);
    const double want[3] = {0.1, 0.35, 0.8};
    for (int k = 0; k < 3 && k < found; k++) check("poly_roots: root", roots[k], want[k], 1e-14);
    check("poly_eval: at 0.5", poly_eval(c, 5, 0.5), 0.4 * 0.15 * -0.3 * 2.5 * -1.0, 1e-15);
    const double none[3] = {1.0, 0.0, 1.0};    // 1 + s^2
    check("poly_roots: none of 1 + s^2", poly_roots(none, 2, -5.0, 5.0, roots), 0, 0.0);
  }

  // the Hermite cubic of r0 = r1 = 1, slopes -1 and 1: s^2 - s + 1, least 0.75 at s = 0.5
  check("hermite_min: least of s^2 - s + 1", hermite_min(1.0, -1.0, 1.0, 1.0), 0.75, 1e-15);
  // slopes -1 and 3 from r0 = 1 to r1 = 2: 2 s^2 - s + 1 (its derivative linear,
  // the quadratic's leading coefficient zero), least 0.875 at s = 0.25
  check("hermite_min: least of 2 s^2 - s + 1", hermite_min(1.0, -1.0, 2.0, 3.0), 0.875, 1e-15);

  printf("passed %d of %d\n", checks - failed, checks);
  return failed == 0 ? 0 : 1;
}
