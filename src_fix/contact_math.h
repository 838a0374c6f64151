/* ----------------------------------------------------------------------
   The contact mathematics of fix nve/subcycle: pure functions of numbers,
   no LAMMPS state. A sphere's first crossing of a wall plane on its parabola
   and a pair's contact entry on a straight line (roots of quadratics); the
   exact binary contact of the harmonic repulsion as an orbit about its apsis
   (its depth by Newton, its time and angle by Gauss-Legendre quadrature, a
   state at any time of it); real roots of polynomials on an interval.
   Tested on their own by tests/cpp/contact_math_test.cpp (tests/test_contact_math.py).
   Documentation: doc/fix_nve_subcycle.md, "Binary contacts".
------------------------------------------------------------------------- */

#ifndef RAREFIED_CONTACT_MATH_H
#define RAREFIED_CONTACT_MATH_H

#include <cmath>

namespace contact_math {

inline double dot3(const double *a, const double *b)
{
  return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

// the dot product over the first D components (D = 2: the plane of a 2D run,
// where the z components are zero and dot3 gives the same number)
template <int D> inline double dot(const double *a, const double *b)
{
  if constexpr (D == 2)
    return a[0] * b[0] + a[1] * b[1];
  else
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}


/* first time s in [0, T] at which c + b s + q s^2 (c >= 0 at s = 0) reaches
   zero while decreasing: a sphere's gap to a wall plane on its parabola.
   Roots from the cancellation-safe form of the quadratic formula. */
inline double first_descent(double c, double b, double q, double T)
{
  if (c < 0.0) c = 0.0;
  double best = INFINITY;
  if (q == 0.0) {
    if (b < 0.0) best = -c / b;
  } else if (c == 0.0 && b == 0.0) {
    if (q < 0.0) best = 0.0;
  } else {
    const double disc = b * b - 4.0 * q * c;
    if (disc >= 0.0) {
      const double sq = sqrt(disc);
      const double big = -0.5 * (b + (b >= 0.0 ? sq : -sq));
      const double roots[2] = {big / q, big != 0.0 ? c / big : INFINITY};
      for (double s : roots) {
        if (!(s >= 0.0)) continue;
        // a crossing downward; a root where the gap rises (just reflected) is not a hit
        if (b + 2.0 * q * s < 0.0 && s < best) best = s;
      }
    }
  }
  return best <= T ? best : INFINITY;
}

/* first time s in [0, T] at which |p + u s| = R, approaching from outside */
inline double contact_entry(const double *p, const double *u, double R, double T)
{
  const double B = dot3(p, u);
  if (B >= 0.0) return INFINITY;
  const double C = dot3(p, p) - R * R;
  if (C <= 0.0) return 0.0;
  const double A = dot3(u, u);
  const double disc = B * B - A * C;
  if (disc < 0.0) return INFINITY;
  const double s = C / (-B + sqrt(disc));
  return s <= T ? s : INFINITY;
}

/* The same contact as an orbit, to stop inside it and go on from there: a
   contact that goes on past the end of a span (straddles it) is stopped there
   exactly and continued exactly from that state in the next span. The orbit
   is symmetric about its apsis (r = r_min, direction a; b is the direction
   of motion there): at signed time sigma from the apsis the relative
   coordinate is at r = r_min + delta s^2 and angle phi, with
       |sigma| = 2 sqrt(delta) int_0^s ds' / sqrt(g),
       |phi|   = 2 sqrt(delta) int_0^s l / r^2 ds' / sqrt(g),
   (exact_contact takes them from 0 to 1; here from 0 to s, by the same
   quadrature on [0, s]), radial speed sign(sigma) sqrt(delta) s sqrt(g) and
   tangential speed l / r. */
struct Orbit {
  double a[3], b[3];      // apsis direction, direction of motion there
  double l, omega2;       // angular momentum per unit reduced mass, K / mu
  double delta, rmin;     // depth, closest distance
  double half_time;       // from the apsis to the contact distance
};

// time and angle from the apsis to s in [0, 1] (24-point Gauss-Legendre)
void orbit_integrals(const Orbit &o, double s, double &time, double &angle);

// the depth delta of a contact whose radial speed at the contact distance R is
// -sqrt(vr2), angular momentum squared l2 per unit reduced mass, by Newton
// from delta0; false if it would reach half of R
bool orbit_depth(double R, double vr2, double l2, double omega2, double delta0,
                 double &delta);

// the exact binary contact from its entry state p, u (|p| = R, approaching) to
// its exit pout, uout, with its duration and depth; false (outputs untouched)
// if it would reach half the contact distance. D = 2 or 3
template <int D>
bool exact_contact(const double *p, const double *u, double R, double omega2, double *pout,
                   double *uout, double &duration, double &depth);

// the orbit through a state p, u inside the contact (|p| < R) and the state's
// signed time sigma from the apsis (< 0 on the way in)
template <int D>
bool orbit_from_state(const double *p, const double *u, double R, double omega2, Orbit &o,
                      double &sigma);

// the relative state at signed time sigma from the apsis, |sigma| <= half_time
template <int D> void orbit_state(const Orbit &o, double sigma, double *p, double *u);

// c[0] + c[1] s + ... + c[n] s^n
inline double poly_eval(const double *c, int n, double s)
{
  double v = c[n];
  for (int k = n - 1; k >= 0; k--) v = v * s + c[k];
  return v;
}

// the smallest value on s in [0, 1] of the cubic Hermite curve of r(0) = r0,
// r(1) = r1 with slopes d0 < 0 and d1 > 0 (derivatives times the interval),
// at the root of its derivative; INFINITY if that root is not in [0, 1]
inline double hermite_min(double r0, double d0, double r1, double d1)
{
  // p'(s) = qa s^2 + qb s + qc on s in [0, 1]
  const double qa = 6.0 * r0 + 3.0 * d0 - 6.0 * r1 + 3.0 * d1;
  const double qb = -6.0 * r0 - 4.0 * d0 + 6.0 * r1 - 2.0 * d1;
  const double qc = d0;
  double s = -1.0;
  if (fabs(qa) < 1e-300) {
    if (qb != 0.0) s = -qc / qb;
  } else {
    const double disc = qb * qb - 4.0 * qa * qc;
    if (disc >= 0.0) {
      const double sq = sqrt(disc);
      const double big = -0.5 * (qb + (qb >= 0.0 ? sq : -sq));
      const double c1 = big / qa, c2 = big != 0.0 ? qc / big : -1.0;
      s = (c1 >= 0.0 && c1 <= 1.0) ? c1 : c2;
    }
  }
  if (s >= 0.0 && s <= 1.0) {
    const double s2 = s * s, s3 = s2 * s;
    return (2 * s3 - 3 * s2 + 1) * r0 + (s3 - 2 * s2 + s) * d0 + (-2 * s3 + 3 * s2) * r1 +
        (s3 - s2) * d1;
  }
  return INFINITY;
}

// the real roots of the polynomial c (degree n <= 6) in the open interval
// (lo, hi), ascending, into out; returns how many
int poly_roots(const double *c, int n, double lo, double hi, double *out);

}    // namespace contact_math

#endif
