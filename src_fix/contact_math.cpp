/* ----------------------------------------------------------------------
   The contact mathematics of fix nve/subcycle. See contact_math.h.
------------------------------------------------------------------------- */

#include "contact_math.h"

#include <algorithm>
#include <cmath>

namespace contact_math {

namespace {

/* Gauss-Legendre nodes and weights of 24 points on [-1, 1], the 12 positive
   ones: for an even integrand f, the integral of f over [0, 1] is the sum of
   w f(x) over them */
constexpr double GL_NODE[12] = {
    0.06405689286260563, 0.1911188674736163, 0.3150426796961634, 0.4337935076260451,
    0.5454214713888396,  0.6480936519369755, 0.7401241915785544, 0.820001985973903,
    0.8864155270044011,  0.9382745520027328, 0.9747285559713095, 0.9951872199970213};
constexpr double GL_WEIGHT[12] = {
    0.12793819534675202, 0.12583745634682825, 0.1216704729278033,  0.11550566805372552,
    0.10744427011596556, 0.09761865210411393, 0.0861901615319532,  0.07334648141108016,
    0.05929858491543636, 0.04427743881741941, 0.02853138862893356, 0.01234122979998869};

inline double orbit_g(const Orbit &o, double s2)
{
  const double r = o.rmin + o.delta * s2;
  return o.l * o.l * (r + o.rmin) / (o.rmin * o.rmin * r * r) + o.omega2 * o.delta * (2.0 - s2);
}

// the relative state p, u split into the radial direction e_r = p / |p| and
// the tangential one e_t (unit, or zero head-on), with the radial speed vr and
// the tangential speed ut; returns |p|
template <int D>
double radial_split(const double *p, const double *u, double *e_r, double *e_t, double &vr,
                    double &ut)
{
  const double r = sqrt(dot<D>(p, p));
  for (int d = 0; d < 3; d++) e_r[d] = e_t[d] = 0.0;
  for (int d = 0; d < D; d++) e_r[d] = p[d] / r;
  vr = dot<D>(u, e_r);
  for (int d = 0; d < D; d++) e_t[d] = u[d] - vr * e_r[d];
  ut = sqrt(dot<D>(e_t, e_t));
  if (ut > 0.0)
    for (int d = 0; d < D; d++) e_t[d] /= ut;
  return r;
}

}    // namespace

// time and angle from the apsis to s in [0, 1]
void orbit_integrals(const Orbit &o, double s, double &time, double &angle)
{
  double tsum = 0.0, asum = 0.0;
  for (int q = 0; q < 12; q++) {
    const double x = s * GL_NODE[q], s2 = x * x;
    const double r = o.rmin + o.delta * s2;
    const double w = GL_WEIGHT[q] / sqrt(orbit_g(o, s2));
    tsum += w;
    asum += w * o.l / (r * r);
  }
  const double scale = 2.0 * sqrt(o.delta) * s;
  time = scale * tsum;
  angle = scale * asum;
}

// the depth of a contact whose radial speed at the contact distance R is
// -sqrt(vr2), angular momentum l per unit reduced mass: the root of
// F(delta) = delta (A(delta) + omega^2 delta / 2) - vr^2 / 2, A the centrifugal
// part. F is increasing and convex, so Newton from the head-on depth
// |vr| / omega (delta0, where F >= 0) falls monotonically onto the root.
// False if it would reach half of R
bool orbit_depth(double R, double vr2, double l2, double omega2, double delta0,
                        double &delta)
{
  delta = delta0;
  if (!(delta < 0.5 * R)) return false;
  const double c = l2 / (2.0 * R * R);
  for (int it = 0; it < 100; it++) {
    const double rm = R - delta;
    const double A = c * (2.0 * R - delta) / (rm * rm);
    const double dA = c * (3.0 * R - delta) / (rm * rm * rm);
    const double F = delta * (A + 0.5 * omega2 * delta) - 0.5 * vr2;
    const double dF = A + delta * dA + omega2 * delta;
    const double step = F / dF;
    if (!(step > 0.0)) break;
    delta -= step;
    if (step <= 1e-16 * delta) break;
  }
  return delta > 0.0;
}

/* The exact binary contact of the harmonic repulsion (doc/fix_nve_subcycle.md,
   "Binary contacts"). At entry the relative coordinate p has |p| = R and the
   relative velocity u approaches; inside, the relative motion is the central
   force problem mu r'' = K (R - r) + L^2 / (mu r^3), whose energy and angular
   momentum are conserved. With delta = R - r_min the depth and
   r = r_min + delta s^2, the time and the angle from r_min to R are
       t = 2 sqrt(delta) int_0^1 ds / sqrt(g),
       phi = 2 sqrt(delta) int_0^1 l / r^2 ds / sqrt(g),
       g = l^2 (r + r_min) / (r_min^2 r^2) + omega^2 delta (2 - s^2)
   (l = |p x u| per unit reduced mass, omega^2 = K / mu): g is smooth and
   positive, so 24-point Gauss-Legendre is exact to round-off. The exit is the
   entry mirrored about the direction of r_min: at angle 2 phi from p, radial
   speed reversed. Returns false (and leaves the outputs alone) if the contact
   would reach half the contact distance, which the sub-steps then resolve. */
template <int D>
bool exact_contact(const double *p, const double *u, double R, double omega2, double *pout,
                   double *uout, double &duration, double &depth)
{
  double e_r[3], e_t[3], vr, ut;
  radial_split<D>(p, u, e_r, e_t, vr, ut);
  if (!(vr < 0.0)) return false;
  // the orbit's depth and its integrals from the apsis to R (orbit_integrals at s = 1)
  Orbit o;
  o.l = R * ut;
  o.omega2 = omega2;
  if (!orbit_depth(R, vr * vr, o.l * o.l, omega2, -vr / sqrt(omega2), o.delta)) return false;
  o.rmin = R - o.delta;
  double half_time, half_angle;
  orbit_integrals(o, 1.0, half_time, half_angle);
  duration = 2.0 * half_time;
  const double theta = 2.0 * half_angle;
  const double ct = cos(theta), st = sin(theta);
  for (int d = 0; d < D; d++) {
    const double out_r = ct * e_r[d] + st * e_t[d];     // exit direction
    const double out_t = -st * e_r[d] + ct * e_t[d];    // tangent there
    pout[d] = R * out_r;
    uout[d] = -vr * out_r + ut * out_t;
  }
  depth = o.delta;
  return true;
}

// the orbit through a state p, u inside the contact (|p| < R); sigma: the
// state's signed time from the apsis (< 0 on the way in)
template <int D>
bool orbit_from_state(const double *p, const double *u, double R, double omega2, Orbit &o,
                      double &sigma)
{
  if (!(dot<D>(p, p) > 0.0)) return false;
  double e_r[3], e_t[3], vr, ut;
  const double r = radial_split<D>(p, u, e_r, e_t, vr, ut);
  o.l = r * ut;
  o.omega2 = omega2;
  // the radial speed it had (and will have) at the contact distance
  const double vr2 = vr * vr + ut * ut + omega2 * (R - r) * (R - r) - o.l * o.l / (R * R);
  if (!(vr2 > 0.0) || !orbit_depth(R, vr2, o.l * o.l, omega2, sqrt(vr2 / omega2), o.delta))
    return false;
  o.rmin = R - o.delta;
  const double s_now = std::min(1.0, sqrt(std::max(0.0, (r - o.rmin) / o.delta)));
  double tau, phi, angle_half;
  orbit_integrals(o, s_now, tau, phi);
  orbit_integrals(o, 1.0, o.half_time, angle_half);
  sigma = vr < 0.0 ? -tau : tau;
  const double ps = vr < 0.0 ? -phi : phi;
  const double c = cos(ps), sn = sin(ps);
  for (int d = 0; d < 3; d++) {
    o.a[d] = c * e_r[d] - sn * e_t[d];
    o.b[d] = sn * e_r[d] + c * e_t[d];
  }
  return true;
}

// the relative state at signed time sigma from the apsis, |sigma| <= half_time
template <int D> void orbit_state(const Orbit &o, double sigma, double *p, double *u)
{
  const double target = std::min(fabs(sigma), o.half_time);
  // s of that time: Newton on the increasing time(s), kept inside a bracket
  double lo = 0.0, hi = 1.0, s = target / o.half_time, time = 0.0, angle = 0.0;
  for (int it = 0; it < 100; it++) {
    orbit_integrals(o, s, time, angle);
    const double f = time - target;
    if (f > 0.0) hi = s; else lo = s;
    const double slope = 2.0 * sqrt(o.delta) / sqrt(orbit_g(o, s * s));
    double next = s - f / slope;
    if (!(next > lo && next < hi)) next = 0.5 * (lo + hi);
    const bool done = fabs(next - s) <= 1e-15 || hi - lo <= 1e-15;
    s = next;
    if (done) break;
  }
  orbit_integrals(o, s, time, angle);
  const double r = o.rmin + o.delta * s * s;
  const double phi = sigma < 0.0 ? -angle : angle;
  const double vr = (sigma < 0.0 ? -1.0 : 1.0) * sqrt(o.delta) * s * sqrt(orbit_g(o, s * s));
  const double vt = o.l / r;
  const double c = cos(phi), sn = sin(phi);
  for (int d = 0; d < D; d++) {
    const double er = c * o.a[d] + sn * o.b[d], et = -sn * o.a[d] + c * o.b[d];
    p[d] = r * er;
    u[d] = vr * er + vt * et;
  }
}

// the real roots of the polynomial c (degree n <= 6) in the open interval
// (lo, hi), ascending, into out; returns how many. The roots of its
// derivative cut the interval into pieces on which it is monotone, and each
// piece whose ends differ in sign holds one root, found by bisection.
int poly_roots(const double *c, int n, double lo, double hi, double *out)
{
  while (n > 0 && c[n] == 0.0) n--;
  if (n == 0) return 0;
  if (n == 1) {
    const double r = -c[0] / c[1];
    if (r > lo && r < hi) {
      out[0] = r;
      return 1;
    }
    return 0;
  }
  double d[6] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0}, crit[6];
  for (int k = 1; k <= n; k++) d[k - 1] = k * c[k];
  const int ncrit = poly_roots(d, n - 1, lo, hi, crit);
  int count = 0;
  double a = lo, fa = poly_eval(c, n, lo);
  for (int k = 0; k <= ncrit; k++) {
    const double b = k < ncrit ? crit[k] : hi;
    const double fb = poly_eval(c, n, b);
    if ((fa < 0.0) != (fb < 0.0)) {
      const bool below = fa < 0.0;
      double l = a, h = b;
      for (int it = 0; it < 200; it++) {
        const double m = 0.5 * (l + h);
        if (!(m > l && m < h)) break;
        if ((poly_eval(c, n, m) < 0.0) == below) l = m; else h = m;
      }
      out[count++] = 0.5 * (l + h);
    }
    a = b;
    fa = fb;
  }
  return count;
}

template bool exact_contact<2>(const double *, const double *, double, double, double *, double *,
                               double &, double &);
template bool exact_contact<3>(const double *, const double *, double, double, double *, double *,
                               double &, double &);
template bool orbit_from_state<2>(const double *, const double *, double, double, Orbit &,
                                  double &);
template bool orbit_from_state<3>(const double *, const double *, double, double, Orbit &,
                                  double &);
template void orbit_state<2>(const Orbit &, double, double *, double *);
template void orbit_state<3>(const Orbit &, double, double *, double *);

}    // namespace contact_math
