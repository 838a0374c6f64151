/* ----------------------------------------------------------------------
   The integration of one contact cluster of fix nve/subcycle. See
   cluster_integrator.h and doc/fix_nve_subcycle.md.
------------------------------------------------------------------------- */

#include "cluster_integrator.h"

#include "contact_math.h"
#include "fix_wall_impulse.h"
#include "pair_harmonic_stochastic.h"

#include "atom.h"
#include "error.h"
#include "update.h"

#include <algorithm>
#include <cmath>

using namespace LAMMPS_NS;
using namespace contact_math;

static constexpr int MAXPARTNER = PartnerTable::MAX;

/* ---------------------------------------------------------------------- */

template <int D, int NM>
ClusterIntegrator<D, NM>::ClusterIntegrator(FixNVESubcycle &fix, std::vector<int> &atoms,
                                            double T) :
    fix(fix), atom(fix.atom), atoms(atoms), T(T), nlocal(fix.atom->nlocal), tag(fix.atom->tag),
    nmembers(NM > 0 ? NM : (int) atoms.size()), stat(fix.stat), walls(fix.walls),
    pair(fix.pair), lo(fix.lo), hi(fix.hi), lo_face(fix.lo_face), hi_face(fix.hi_face),
    mem(fix.cluster_members), links(fix.cluster_links), candidates(fix.cluster_events),
    mcontact(fix.member_contacts), owner(atoms[0] < fix.atom->nlocal)
{
  const int n = size();
  const int nc = D * n;

  // scratch, grown once: X V A X1 V1 Xa Va k1 k2 k3 k4 Y (nc each), vmax dvmax bound (n)
  auto &work = fix.work;
  if ((int) work.size() < 12 * nc + 3 * n) work.resize(12 * nc + 3 * n);
  X = work.data(), V = X + nc, A = V + nc, X1 = A + nc, V1 = X1 + nc,
  Xa = V1 + nc, Va = Xa + nc, k1 = Va + nc, k2 = k1 + nc, k3 = k2 + nc,
  k4 = k3 + nc, Y = k4 + nc, vmax2 = Y + nc, dvmax2 = vmax2 + n,
  bound = dvmax2 + n;
}

/* ----------------------------------------------------------------------
   the members' masses, radii, states and accelerations
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::load_members()
{
  const int n = size();
  const auto &vel = fix.vel, &acc = fix.acc;
  mem.resize(n);
  for (int p = 0; p < n; p++) {
    const int i = atoms[p];
    mem[p] = {i, atom->rmass[i], atom->radius[i],
              walls && (atom->mask[i] & walls->groupbit) ? 1 : 0};
    for (int d = 0; d < D; d++) {
      X[D * p + d] = atom->x[i][d];
      V[D * p + d] = vel[3 * i + d];
      A[D * p + d] = acc[3 * i + d];
    }
  }
}

template <int D, int NM> int ClusterIntegrator<D, NM>::member_of(int i) const
{
  const int n = size();
  for (int p = 0; p < n; p++)
    if (atoms[p] == i) return p;
  return -1;
}

/* ----------------------------------------------------------------------
   the link of members p and q (fresh: drawn ahead), with its contact
   distance, stiffness and state; it sets the sub-step and whether the
   cluster's relative motion stays linear
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::add_link(int p, int q, int fresh)
{
  const int i = atoms[p], j = atoms[q];
  Link l;
  l.a = p;
  l.b = q;
  l.R = mem[p].radius + mem[q].radius;
  l.k = pair->stiffness(atom->type[i], atom->type[j]);
  double del[3] = {0.0, 0.0, 0.0};
  for (int d = 0; d < D; d++) del[d] = X[D * p + d] - X[D * q + d];
  l.active = dot3(del, del) < l.R * l.R ? 1 : 0;
  l.fresh = fresh;
  l.touched = 0;
  nactive += l.active;
  links.push_back(l);
  const double mu = mem[p].m * mem[q].m / (mem[p].m + mem[q].m);
  hsub = std::min(hsub, M_PI * sqrt(mu / l.k) / fix.substeps);
  double w[3] = {0.0, 0.0, 0.0};
  for (int d = 0; d < D; d++) w[d] = A[D * p + d] - A[D * q + d];
  if (0.5 * sqrt(dot3(w, w)) * T * T > 1e-13 * l.R) linear = false;
}

/* ----------------------------------------------------------------------
   the interacting pairs among the members: the pair style's interacting
   encounters (partner indices of ContactClusters::build) and the pairs outside the
   vicinity at the step start drawn to interact ahead (draw_ahead: a pure
   function of the two atoms, so every rank finds the same links)
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::find_links()
{
  const int n = size();
  const auto &partners = fix.partners;
  links.clear();
  for (int p = 0; p < n; p++) {
    const int i = atoms[p];
    const tagint *ptags = &partners.tag[(std::size_t) i * MAXPARTNER];
    const int *pindex = &partners.index[(std::size_t) i * MAXPARTNER];
    for (int k = 0; k < partners.count[i]; k++) {
      if (ptags[k] < tag[i]) continue;
      const int j = pindex[k];
      const int q = j >= 0 ? member_of(j) : -1;
      if (q >= 0) add_link(p, q, 0);
    }
  }
  // in the order of the members (sorted by ID), whatever the order of the
  // partners: the forces of a member's links are summed in the same order on
  // every rank and every run
  std::sort(links.begin(), links.end(),
            [](const Link &l, const Link &m) { return l.a != m.a ? l.a < m.a : l.b < m.b; });
  {
    double **x = atom->x;
    const bigint step = fix.update->ntimestep;
    for (int p = 0; p < n; p++) {
      for (int q = p + 1; q < n; q++) {
        const int i = atoms[p], j = atoms[q];
        // within the joining bound now, outside the vicinity at the step start
        const double delx = x[i][0] - x[j][0];
        const double dely = x[i][1] - x[j][1];
        const double delz = x[i][2] - x[j][2];
        const double rsq = delx * delx + dely * dely + delz * delz;
        const double radsum = mem[p].radius + mem[q].radius;
        const double vdist = fix.vicinity * radsum;
        if (fix.start_distsq(i, j) < vdist * vdist) continue;
        // only a pair that may touch (the joining test of ContactClusters::close, on
        // numbers every rank of the cluster has)
        double dmin = NAN;
        if (!fix.clustering.may_touch(i, j, radsum, rsq, T, dmin)) continue;
        if (pair->draw_interaction(tag[i], tag[j], step)) add_link(p, q, 1);
      }
    }
  }
  nlink = links.size();
  L = links.data();
  M = mem.data();
  // each member's links in contact
  mcontact.assign(n, 0);
  for (const auto &l : links)
    if (l.active) mcontact[l.a]++, mcontact[l.b]++;
}

/* ----------------------------------------------------------------------
   the events that may happen within the span: every link's entry or exit,
   and the walls within a member's travel (a wall plane farther than the
   member's travel cannot be reached within the span; the bounds of
   ContactClusters::build)
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::find_events()
{
  const int n = size();
  candidates.clear();
  fix.wall_reachable.assign(6 * n, 0);
  reachable = fix.wall_reachable.data();
  for (int l = 0; l < nlink; l++) candidates.push_back({EventKind::LINK, l, 0, 0});
  for (int p = 0; p < n; p++) {
    if (!mem[p].walled) continue;
    const double span = fix.travel[atoms[p]] + mem[p].radius;
    for (int d = 0; d < D; d++) {
      if (lo_face[d] >= 0 && X[D * p + d] - lo[d] <= span) {
        candidates.push_back({EventKind::WALL, p, d, -1});
        reachable[6 * p + 2 * d] = 1;
      }
      if (hi_face[d] >= 0 && hi[d] - X[D * p + d] <= span) {
        candidates.push_back({EventKind::WALL, p, d, 1});
        reachable[6 * p + 2 * d + 1] = 1;
      }
    }
  }
  ncand = candidates.size();
  E = candidates.data();
}

/* ----------------------------------------------------------------------
   a knot of member p's path (count_passes): where its motion leaves its
   parabola, with its state there (vin: the velocity before, if it changed)
------------------------------------------------------------------------- */

template <int D, int NM>
void ClusterIntegrator<D, NM>::knot(int p, double when, const double *vin, int contact)
{
  const int i = atoms[p];
  if (i >= nlocal) return;
  double xk[3] = {0.0, 0.0, atom->x[i][2]}, vi[3] = {0.0, 0.0, 0.0}, vo[3] = {0.0, 0.0, 0.0};
  for (int d = 0; d < D; d++) {
    xk[d] = X[D * p + d];
    vi[d] = vin ? vin[d] : V[D * p + d];
    vo[d] = V[D * p + d];
  }
  fix.record_knot(i, fix.span_start + when, xk, vi, vo, contact);
}

/* ----------------------------------------------------------------------
   accelerations of the members at positions P (forces of the active links)
------------------------------------------------------------------------- */

template <int D, int NM>
inline void ClusterIntegrator<D, NM>::accel(const double *P, double *out)
{
  const int nc = D * size();
  for (int c = 0; c < nc; c++) out[c] = A[c];
  for (int li = 0; li < nlink; li++) {
    const Link &l = L[li];
    if (!l.active) continue;
    double del[D];
    for (int d = 0; d < D; d++) del[d] = P[D * l.a + d] - P[D * l.b + d];
    const double r = sqrt(dot<D>(del, del));
    if (r == 0.0) continue;
    // the spring of the contact (paper, eq. springfrommd), continued smoothly
    // past r_i + r_j until the exit is located
    const double fpair = l.k * (l.R - r) / r;
    const double ma = M[l.a].m, mb = M[l.b].m;
    if (ma == 1.0 && mb == 1.0) {
      // x / 1 is x exactly: the same numbers without two divisions on the
      // critical path of every stage (the paper's unit masses)
      for (int d = 0; d < D; d++) {
        out[D * l.a + d] += fpair * del[d];
        out[D * l.b + d] -= fpair * del[d];
      }
    } else {
      for (int d = 0; d < D; d++) {
        out[D * l.a + d] += fpair * del[d] / ma;
        out[D * l.b + d] -= fpair * del[d] / mb;
      }
    }
  }
}

/* ----------------------------------------------------------------------
   one RK4 step of length h from X0, V0 into Xo, Vo (the second-order form)
------------------------------------------------------------------------- */

template <int D, int NM>
void ClusterIntegrator<D, NM>::rk4(const double *X0, const double *V0, double h, double *Xo,
                                   double *Vo)
{
  const int nc = D * size();
  accel(X0, k1);
  for (int c = 0; c < nc; c++) Y[c] = X0[c] + 0.5 * h * V0[c];
  accel(Y, k2);
  for (int c = 0; c < nc; c++) Y[c] = X0[c] + 0.5 * h * V0[c] + 0.25 * h * h * k1[c];
  accel(Y, k3);
  for (int c = 0; c < nc; c++) Y[c] = X0[c] + h * V0[c] + 0.5 * h * h * k2[c];
  accel(Y, k4);
  for (int c = 0; c < nc; c++) {
    Xo[c] = X0[c] + h * V0[c] + h * h / 6.0 * (k1[c] + k2[c] + k3[c]);
    Vo[c] = V0[c] + h / 6.0 * (k1[c] + 2.0 * k2[c] + 2.0 * k3[c] + k4[c]);
  }
}

/* ----------------------------------------------------------------------
   the gap of event e at positions P: > 0 before the event, <= 0 once it
   happened (a link's distance from the contact distance, signed by its
   state; a member's distance from a wall plane)
------------------------------------------------------------------------- */

template <int D, int NM>
double ClusterIntegrator<D, NM>::gap(const Event &e, const double *P) const
{
  if (e.kind == EventKind::LINK) {
    const auto &l = L[e.id];
    double del[D];
    for (int d = 0; d < D; d++) del[d] = P[D * l.a + d] - P[D * l.b + d];
    const double g = sqrt(dot<D>(del, del)) - l.R;
    return l.active ? -g : g;    // > 0 before the event, <= 0 once it happened
  }
  const double plane = e.side < 0 ? lo[e.dim] + M[e.id].radius : hi[e.dim] - M[e.id].radius;
  return e.side < 0 ? P[D * e.id + e.dim] - plane : plane - P[D * e.id + e.dim];
}

/* ----------------------------------------------------------------------
   event e happens at time `when` of the span: a link enters or leaves its
   contact, or a member is put onto a wall plane and reflected there
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::apply(const Event &e, double when)
{
  if (e.kind == EventKind::LINK) {
    auto &l = links[e.id];
    knot(l.a, when, nullptr, mcontact[l.a] > 0);
    knot(l.b, when, nullptr, mcontact[l.b] > 0);
    l.active = !l.active;
    if (l.active) l.touched = 1;
    nactive += l.active ? 1 : -1;
    mcontact[l.a] += l.active ? 1 : -1;
    mcontact[l.b] += l.active ? 1 : -1;
    if (l.active && atoms[l.a] < nlocal) stat[FixNVESubcycle::CONTACTS] += 1.0;
  } else if (e.kind == EventKind::WALL) {
    const int p = e.id, d = e.dim;
    X[D * p + d] = e.side < 0 ? lo[d] + mem[p].radius : hi[d] - mem[p].radius;
    if (atoms[p] < nlocal) {
      walls->record_hit(e.side < 0 ? lo_face[d] : hi_face[d],
                        2.0 * mem[p].m * fabs(V[D * p + d]));
      stat[FixNVESubcycle::WALL_HITS] += 1.0;
    }
    double vin[D];
    for (int c = 0; c < D; c++) vin[c] = V[D * p + c];
    V[D * p + d] = -V[D * p + d];
    knot(p, when, vin, mcontact[p] > 0);
  }
}

/* ----------------------------------------------------------------------
   penetration: the smallest centre distance of an active link over a
   sub-step, from the cubic Hermite interpolant of r(t) and dr/dt
------------------------------------------------------------------------- */

template <int D, int NM>
void ClusterIntegrator<D, NM>::track_penetration(const double *X0, const double *V0,
                                                 const double *Xe, const double *Ve, double h)
{
  for (int li = 0; li < nlink; li++) {
    const Link &l = L[li];
    if (!l.active || atoms[l.a] >= nlocal) continue;
    double p0[D], u0[D], p1[D], u1[D];
    for (int d = 0; d < D; d++) {
      p0[d] = X0[D * l.a + d] - X0[D * l.b + d];
      u0[d] = V0[D * l.a + d] - V0[D * l.b + d];
      p1[d] = Xe[D * l.a + d] - Xe[D * l.b + d];
      u1[d] = Ve[D * l.a + d] - Ve[D * l.b + d];
    }
    const double r0 = sqrt(dot<D>(p0, p0)), r1 = sqrt(dot<D>(p1, p1));
    double rmin = std::min(r0, r1);
    if (r0 > 0.0 && r1 > 0.0) {
      const double d0 = dot<D>(p0, u0) / r0 * h, d1 = dot<D>(p1, u1) / r1 * h;
      if (d0 < 0.0 && d1 > 0.0) rmin = std::min(rmin, hermite_min(r0, d0, r1, d1));
    }
    stat[FixNVESubcycle::PENETRATION] = std::max(stat[FixNVESubcycle::PENETRATION], l.R - rmin);
  }
}

/* ----------------------------------------------------------------------
   the largest speed of each member, sampled at every state it passes
   (squared: the square root of the largest square is the largest root)
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::sample_speeds()
{
  const int n = size();
  for (int p = 0; p < n; p++) vmax2[p] = std::max(vmax2[p], dot<D>(&V[D * p], &V[D * p]));
}

/* ----------------------------------------------------------------------
   whether nothing else can happen in the cluster within `within` of a
   contact of link li whose relative speed stays below `speed`: a bound on
   each member's speed meanwhile (the pair's at most that of its centre of
   mass plus its share of the relative speed, the others' that of their
   parabola), and every other gap larger than what its atoms can close
------------------------------------------------------------------------- */

template <int D, int NM>
bool ClusterIntegrator<D, NM>::alone_for(int li, double speed, double within)
{
  const int n = size();
  const Link &l = L[li];
  const double ma = M[l.a].m, mb = M[l.b].m, mass = ma + mb;
  for (int q = 0; q < n; q++) {
    double w[3] = {0.0, 0.0, 0.0};
    double share = 0.0;
    if (q == l.a || q == l.b) {
      for (int d = 0; d < D; d++) w[d] = (ma * V[D * l.a + d] + mb * V[D * l.b + d]) / mass;
      share = (q == l.a ? mb : ma) / mass;
    } else {
      for (int d = 0; d < D; d++) w[d] = V[D * q + d];
    }
    bound[q] = (sqrt(dot<D>(w, w)) + sqrt(dot<D>(&A[D * q], &A[D * q])) * within +
                share * speed) * (1.0 + 1e-9);
  }
  for (int ci = 0; ci < ncand; ci++) {
    const Event &e = E[ci];
    if (e.kind == EventKind::LINK && e.id == li) continue;
    const double closing =
        (e.kind == EventKind::LINK ? bound[L[e.id].a] + bound[L[e.id].b] : bound[e.id]) * within;
    if (!(gap(e, X) > closing + 1e-12 * l.R)) return false;
  }
  return true;
}

/* ----------------------------------------------------------------------
   the cluster over `within` with link li in contact (alone_for's bounds),
   the pair ending in the relative state prel, urel: the others on their
   parabolas, the pair's centre of mass on its own
------------------------------------------------------------------------- */

template <int D, int NM>
void ClusterIntegrator<D, NM>::jump(int li, double within, const double *prel,
                                    const double *urel)
{
  const int n = size();
  const Link &l = L[li];
  const double ma = M[l.a].m, mb = M[l.b].m, mass = ma + mb;
  for (int q = 0; q < n; q++) vmax2[q] = std::max(vmax2[q], bound[q] * bound[q]);
  for (int q = 0; q < n; q++) {
    if (q == l.a || q == l.b) continue;
    for (int d = 0; d < D; d++) {
      X[D * q + d] += (V[D * q + d] + 0.5 * A[D * q + d] * within) * within;
      V[D * q + d] += A[D * q + d] * within;
    }
  }
  for (int d = 0; d < D; d++) {
    const double acm = (ma * A[D * l.a + d] + mb * A[D * l.b + d]) / mass;
    double xc = (ma * X[D * l.a + d] + mb * X[D * l.b + d]) / mass;
    double vc = (ma * V[D * l.a + d] + mb * V[D * l.b + d]) / mass;
    xc += (vc + 0.5 * acm * within) * within;
    vc += acm * within;
    X[D * l.a + d] = xc + (mb / mass) * prel[d];
    X[D * l.b + d] = xc - (ma / mass) * prel[d];
    V[D * l.a + d] = vc + (mb / mass) * urel[d];
    V[D * l.b + d] = vc - (ma / mass) * urel[d];
  }
}

/* ----------------------------------------------------------------------
   the span's end up to the round-off of the event times summed into t: no
   event is resolved in what is left (it could only be found again at a
   sub-step too short to move the atoms, a sphere reflected back and forth)
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::finish_rest(double rest)
{
  const int nc = D * size();
  if (nactive == 0) {
    for (int c = 0; c < nc; c++) {
      X[c] += (V[c] + 0.5 * A[c] * rest) * rest;
      V[c] += A[c] * rest;
    }
  } else {
    rk4(X, V, rest, X1, V1);
    std::swap(X, X1);
    std::swap(V, V1);
  }
  // a sphere that crossed a wall plane in it is put back onto the plane and
  // reflected there, its hit counted as any other
  for (int ci = 0; ci < ncand; ci++)
    if (E[ci].kind == EventKind::WALL && gap(E[ci], X) < 0.0) apply(E[ci], T);
  t = T;
}

/* ----------------------------------------------------------------------
   no pair in contact, no relative acceleration: exact free flight to the
   next entry or wall (or the span's end), the entry solved exactly if it can
   be (exact_entry)
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::free_flight(double rest)
{
  const int n = size();
  const int nc = D * n;
  double s = rest;
  Event next{EventKind::NONE, 0, 0, 0};
  for (int li = 0; li < nlink; li++) {
    const auto &l = L[li];
    double p[3] = {0.0, 0.0, 0.0}, u[3] = {0.0, 0.0, 0.0};
    for (int d = 0; d < D; d++) {
      p[d] = X[D * l.a + d] - X[D * l.b + d];
      u[d] = V[D * l.a + d] - V[D * l.b + d];
    }
    const double se = contact_entry(p, u, l.R, rest);
    if (li == exited && !(se > 0.0)) continue;
    if (se < s) s = se, next = {EventKind::LINK, li, 0, 0};
  }
  for (int p = 0; p < n; p++) {
    if (!mem[p].walled) continue;
    int dim, side;
    const double sw = fix.next_wall(&X[D * p], &V[D * p], &A[D * p], mem[p].radius, rest,
                                    &reachable[6 * p], dim, side);
    if (sw < s) s = sw, next = {EventKind::WALL, p, dim, side};
  }
  for (int c = 0; c < nc; c++) {
    X[c] += (V[c] + 0.5 * A[c] * s) * s;
    V[c] += A[c] * s;
  }
  if (fix.binary_exact && next.kind == EventKind::LINK && exact_entry(next, s)) return;
  t = (next.kind == EventKind::NONE) ? T : t + s;
  apply(next, t);
  if (next.kind != EventKind::NONE) exited = -1;
  sample_speeds();
}

/* ----------------------------------------------------------------------
   a contact begins (the entry `next`, s after t) while no other pair
   overlaps: solved exactly if nothing else can happen in the cluster
   meanwhile (else false, and the sub-steps take it); one that goes on past
   the span's end is stopped there on its orbit and continued from it in the
   next span
------------------------------------------------------------------------- */

template <int D, int NM>
bool ClusterIntegrator<D, NM>::exact_entry(const Event &next, double s)
{
  Link &l = links[next.id];
  const double ma = M[l.a].m, mb = M[l.b].m, mass = ma + mb;
  const double omega2 = l.k * mass / (ma * mb);
  double p[3] = {0.0, 0.0, 0.0}, u[3] = {0.0, 0.0, 0.0}, pout[3], uout[3];
  for (int d = 0; d < D; d++) {
    p[d] = X[D * l.a + d] - X[D * l.b + d];
    u[d] = V[D * l.a + d] - V[D * l.b + d];
  }
  double duration = 0.0, depth = 0.0;
  const bool solved = exact_contact<D>(p, u, l.R, omega2, pout, uout, duration, depth);
  const bool ends = t + s + duration <= T;
  const double within = ends ? duration : T - (t + s);
  Orbit orbit;
  double sigma = 0.0;
  bool alone = solved && alone_for(next.id, sqrt(dot<D>(u, u)), within);
  if (alone && !ends) {
    alone = orbit_from_state<D>(p, u, l.R, omega2, orbit, sigma);
    if (alone) orbit_state<D>(orbit, sigma + within, pout, uout);
  }
  if (!alone) return false;
  knot(l.a, t + s, nullptr, 0);
  knot(l.b, t + s, nullptr, 0);
  jump(next.id, within, pout, uout);
  l.touched = 1;
  if (atoms[l.a] < nlocal) {
    stat[FixNVESubcycle::CONTACTS] += 1.0;
    stat[FixNVESubcycle::CONTACT_TIME] += within;
    stat[FixNVESubcycle::PENETRATION] = std::max(stat[FixNVESubcycle::PENETRATION], depth);
    if (ends) stat[FixNVESubcycle::EXACT_CONTACTS] += 1.0;
  }
  if (ends) {
    knot(l.a, t + s + duration, nullptr, 1);
    knot(l.b, t + s + duration, nullptr, 1);
    exited = next.id;
    t += s + duration;
    if (!(t < T)) t = T;
  } else {
    // in contact at the span's end
    l.active = 1;
    nactive = 1;
    mcontact[l.a] = mcontact[l.b] = 1;
    t = T;
  }
  sample_speeds();
  return true;
}

/* ----------------------------------------------------------------------
   one contact in progress at the span's start (begun in an earlier span):
   continued exactly on its orbit to its exit, or to the span's end, if
   nothing else can happen in the cluster meanwhile; false if not
------------------------------------------------------------------------- */

template <int D, int NM> bool ClusterIntegrator<D, NM>::continue_orbit(double rest)
{
  int li = 0;
  while (!L[li].active) li++;
  Link &l = links[li];
  const double ma = M[l.a].m, mb = M[l.b].m, mass = ma + mb;
  double p[3] = {0.0, 0.0, 0.0}, u[3] = {0.0, 0.0, 0.0}, pout[3], uout[3];
  for (int d = 0; d < D; d++) {
    p[d] = X[D * l.a + d] - X[D * l.b + d];
    u[d] = V[D * l.a + d] - V[D * l.b + d];
  }
  Orbit orbit;
  double sigma = 0.0;
  if (!orbit_from_state<D>(p, u, l.R, l.k * mass / (ma * mb), orbit, sigma)) return false;
  const double left = std::max(0.0, orbit.half_time - sigma);
  const bool ends = t + left <= T;
  const double within = ends ? left : rest;
  // the relative speed is largest at the contact distance
  double overlap = l.R - sqrt(dot<D>(p, p));
  const double speed = sqrt(dot<D>(u, u) + orbit.omega2 * overlap * overlap);
  if (!alone_for(li, speed, within)) return false;
  orbit_state<D>(orbit, ends ? orbit.half_time : sigma + within, pout, uout);
  jump(li, within, pout, uout);
  if (atoms[l.a] < nlocal) {
    stat[FixNVESubcycle::CONTACT_TIME] += within;
    stat[FixNVESubcycle::PENETRATION] = std::max(stat[FixNVESubcycle::PENETRATION], orbit.delta);
    if (ends) stat[FixNVESubcycle::EXACT_CONTACTS] += 1.0;
  }
  if (ends) {
    knot(l.a, t + left, nullptr, 1);
    knot(l.b, t + left, nullptr, 1);
    l.active = 0;
    nactive = 0;
    mcontact[l.a] = mcontact[l.b] = 0;
    exited = li;
    t += left;
    if (!(t < T)) t = T;
  } else {
    t = T;
  }
  sample_speeds();
  return true;
}

/* ----------------------------------------------------------------------
   the length of the sub-step from X, V at which event e happens, e having
   happened by the trial sub-step htrial (its gap there g1 <= 0): [ha, hb]
   brackets it, gap > 0 at ha, <= 0 at hb, narrowed by the Illinois iteration
   on the sub-step length; returns hb
------------------------------------------------------------------------- */

template <int D, int NM>
double ClusterIntegrator<D, NM>::locate(const Event &e, double htrial, double g1)
{
  // Just after an entry the gap starts at 0: halve until it is positive (a
  // graze shorter than the sub-step ends inside it)
  double ha = 0.0, ga = gap(e, X), hb = htrial, gb = g1;
  for (int halve = 0; !(ga > 0.0) && halve < 60; halve++) {
    const double hm = 0.5 * hb;
    rk4(X, V, hm, Xa, Va);
    const double gm = gap(e, Xa);
    if (gm > 0.0) {
      ha = hm;
      ga = gm;
    } else {
      hb = hm;
      gb = gm;
    }
  }
  if (!(ga > 0.0)) ha = 0.0;
  int kept = 0;
  for (int it = 0; it < 200 && ga > 0.0 && hb - ha > 1e-15 * htrial; it++) {
    double hc = (ga - gb != 0.0) ? hb - gb * (hb - ha) / (gb - ga) : 0.5 * (ha + hb);
    if (!(hc > ha && hc < hb)) hc = 0.5 * (ha + hb);
    rk4(X, V, hc, Xa, Va);
    const double gc = gap(e, Xa);
    if (gc <= 0.0) {
      hb = hc;
      gb = gc;
      if (kept == -1) ga *= 0.5;
      kept = -1;
    } else {
      ha = hc;
      ga = gc;
      if (kept == 1) gb *= 0.5;
      kept = 1;
    }
  }
  return hb;
}

/* ----------------------------------------------------------------------
   an RK4 sub-step, cut at the first event inside it
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::substep(double rest)
{
  const int n = size();
  const double htrial = std::min(hsub, rest);
  double h = htrial;
  rk4(X, V, htrial, X1, V1);
  Event first{EventKind::NONE, 0, 0, 0};
  for (int ci = 0; ci < ncand; ci++) {
    const Event &e = E[ci];
    const double g1 = gap(e, X1);
    if (!(g1 <= 0.0)) continue;
    const double hb = locate(e, htrial, g1);
    if (first.kind == EventKind::NONE || hb < h) {
      h = hb;
      first = e;
    }
  }
  if (first.kind != EventKind::NONE) rk4(X, V, h, X1, V1);
  track_penetration(X, V, X1, V1, h);
  for (int p = 0; p < n; p++) {
    double dv[D];
    for (int d = 0; d < D; d++) dv[d] = V1[D * p + d] - V[D * p + d];
    dvmax2[p] = std::max(dvmax2[p], dot<D>(dv, dv));
  }
  for (int li = 0; li < nlink; li++)
    if (L[li].active && atoms[L[li].a] < nlocal) stat[FixNVESubcycle::CONTACT_TIME] += h;
  if (owner) stat[FixNVESubcycle::SUBSTEPS] += 1.0;
  std::swap(X, X1);
  std::swap(V, V1);
  t = (first.kind == EventKind::NONE && htrial >= rest) ? T : t + h;
  apply(first, t);
  sample_speeds();
}

/* ----------------------------------------------------------------------
   after the span: the encounters drawn ahead, the local members' end states
   and path bounds
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::finish()
{
  const int n = size();
  // the encounters drawn ahead that touched: the pair style sees them begin at
  // the step end (the step check keeps them in the vicinity there), interacting
  // even if their contact goes on (carried)
  for (const auto &l : links) {
    if (!l.fresh) continue;
    if (l.touched && atoms[l.a] < nlocal) stat[FixNVESubcycle::ANTICIPATED] += 1.0;
    if (l.active) pair->carried.emplace_back(tag[atoms[l.a]], tag[atoms[l.b]]);
  }

  for (int p = 0; p < n; p++) {
    const int i = atoms[p];
    if (i >= nlocal) continue;
    fix.tail_contact[i] = mcontact[p] > 0 ? 1 : 0;
    // span_path: between two samples the speed exceeds theirs by
    // at most about the velocity change of a sub-step (the force is smooth
    // within it), counted twice
    fix.span_path[i] = (sqrt(vmax2[p]) + 2.0 * sqrt(dvmax2[p])) * T * (1.0 + 1e-9);
    for (int d = 0; d < D; d++) {
      atom->x[i][d] = X[D * p + d];
      atom->v[i][d] = V[D * p + d];
    }
  }
}

/* ----------------------------------------------------------------------
   the cluster over the span: from event to event until its end
------------------------------------------------------------------------- */

template <int D, int NM> void ClusterIntegrator<D, NM>::run()
{
  const int n = size();
  load_members();
  find_links();
  if (owner) {
    stat[FixNVESubcycle::CLUSTERS] += 1.0;
    stat[FixNVESubcycle::LARGEST_CLUSTER] =
        std::max(stat[FixNVESubcycle::LARGEST_CLUSTER], (double) n);
  }
  find_events();
  for (int p = 0; p < n; p++) vmax2[p] = dvmax2[p] = 0.0;
  sample_speeds();

  t = 0.0;
  long iterations = 0;
  exited = -1;
  while (t < T) {
    if (++iterations > 100000000L)
      fix.error->one(FLERR,
                     "Fix nve/subcycle: a contact cluster of atom {} did not finish its step",
                     tag[atoms[0]]);
    const double rest = T - t;
    if (rest <= 1e-13 * T) {
      finish_rest(rest);
      break;
    }
    if (nactive == 0 && linear) {
      free_flight(rest);
      continue;
    }
    if (fix.binary_exact && linear && nactive == 1 && t == 0.0 && continue_orbit(rest)) continue;
    substep(rest);
  }
  finish();
}

template class LAMMPS_NS::ClusterIntegrator<2, 2>;
template class LAMMPS_NS::ClusterIntegrator<2, 0>;
template class LAMMPS_NS::ClusterIntegrator<3, 2>;
template class LAMMPS_NS::ClusterIntegrator<3, 0>;
