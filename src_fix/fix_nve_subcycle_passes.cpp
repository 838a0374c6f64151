/* ----------------------------------------------------------------------
   Fix nve/subcycle: the encounters that begin and end within a step
   (count_passes), found on the paths the atoms took (their knots). See
   fix_nve_subcycle.h and doc/fix_nve_subcycle.md.
------------------------------------------------------------------------- */

#include "fix_nve_subcycle.h"

#include "contact_math.h"
#include "fix_stochastic_encounters.h"
#include "pair_harmonic_stochastic.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "update.h"

#include <algorithm>
#include <cmath>

using namespace LAMMPS_NS;
using namespace contact_math;

namespace {

// count_entries: whether a pair is inside the vicinity, and how many times it entered
struct Entries {
  bool inside;
  int entries = 0;
  void see(bool now)
  {
    if (now != inside) {
      if (now) entries++;
      inside = now;
    }
  }
};

}    // namespace

/* ----------------------------------------------------------------------
   a knot of local atom i's path at time t of the step (count_passes):
   position, velocity before and after, and whether the piece that ends here
   was in contact. Beyond MAX_KNOTS the last knot is replaced, and the piece
   that ends at it followed as a contact (a cubic through its ends' states).
------------------------------------------------------------------------- */

void FixNVESubcycle::record_knot(int i, double t, const double *x, const double *vin,
                                 const double *vout, int contact)
{
  int &n = nknot[i];
  int slot = n;
  if (n == MAX_KNOTS) {
    slot = MAX_KNOTS - 1;
    contact = 1;
  } else {
    n++;
  }
  Knot &k = knots[(std::size_t) i * MAX_KNOTS + slot];
  k.t = std::min(std::max(t, 0.0), update->dt);
  for (int d = 0; d < 3; d++) {
    k.x[d] = x[d];
    k.vin[d] = vin[d];
    k.vout[d] = vout[d];
  }
  k.contact = contact;
}

/* ----------------------------------------------------------------------
   the position of atom a on its piece k (from knot k to k + 1; knot 0 is the
   step start, knot nknot + 1 its end) as a cubic c[0] + c[1] s + c[2] s^2 +
   c[3] s^3 in s = t - ta: its parabola from knot k, or, for a piece in
   contact, the cubic Hermite curve of the two knots' positions and velocities
------------------------------------------------------------------------- */

void FixNVESubcycle::piece_poly(int a, int k, double ta, double (*c)[3]) const
{
  const double T = update->dt;
  const int m = nknot[a];
  const Knot *K = &knots[(std::size_t) a * MAX_KNOTS];
  const double t0 = k == 0 ? 0.0 : K[k - 1].t;
  const double *X0 = k == 0 ? &x0[3 * (std::size_t) a] : K[k - 1].x;
  const double *U0 = k == 0 ? &vel0[3 * (std::size_t) a] : K[k - 1].vout;
  const bool last = k == m;
  const int contact = last ? tail_contact[a] : K[k].contact;
  const double sg = ta - t0;
  if (!contact) {
    const double *A = &acc[3 * (std::size_t) a];
    for (int d = 0; d < 3; d++) {
      c[0][d] = X0[d] + (U0[d] + 0.5 * A[d] * sg) * sg;
      c[1][d] = U0[d] + A[d] * sg;
      c[2][d] = 0.5 * A[d];
      c[3][d] = 0.0;
    }
    return;
  }
  const double t1 = last ? T : K[k].t;
  const double *X1 = last ? &xend[3 * (std::size_t) a] : K[k].x;
  const double *U1 = last ? &vend[3 * (std::size_t) a] : K[k].vin;
  const double h = t1 - t0;
  for (int d = 0; d < 3; d++) {
    const double b1 = U0[d];
    const double b2 = h > 0.0 ? (3.0 * (X1[d] - X0[d]) / h - 2.0 * U0[d] - U1[d]) / h : 0.0;
    const double b3 = h > 0.0 ? (2.0 * (X0[d] - X1[d]) / h + U0[d] + U1[d]) / (h * h) : 0.0;
    c[0][d] = X0[d] + ((b3 * sg + b2) * sg + b1) * sg;
    c[1][d] = b1 + (2.0 * b2 + 3.0 * b3 * sg) * sg;
    c[2][d] = b2 + 3.0 * b3 * sg;
    c[3][d] = b3;
  }
}

/* ----------------------------------------------------------------------
   how many times atoms i and j entered the vicinity V = F (r_i + r_j) during
   the step, on their paths (knots): inside at the start (s0) and at the end
   (s1) as the pair style tests them; in between, on each interval where both
   follow one piece, |x_i - x_j|^2 - V^2 is a polynomial (degree 2 for two
   parabolas of the same acceleration, at most 6), whose sign is read at its
   extrema and at the interval's end
------------------------------------------------------------------------- */

int FixNVESubcycle::count_entries(int i, int j, double V, bool s0, bool s1, double T) const
{
  const int mi = nknot[i], mj = nknot[j];
  const Knot *Ki = &knots[(std::size_t) i * MAX_KNOTS];
  const Knot *Kj = &knots[(std::size_t) j * MAX_KNOTS];
  Entries state{s0};
  int ki = 0, kj = 0;
  double ta = 0.0;
  while (true) {
    // the ends of the two atoms' current pieces (the last ends with the step)
    const double ei = ki == mi ? T : Ki[ki].t, ej = kj == mj ? T : Kj[kj].t;
    const double tb = std::min(ei, ej);
    const bool final = (ki == mi && ei <= tb) && (kj == mj && ej <= tb);
    if (tb > ta) {
      double ci[4][3], cj[4][3], p[4][3];
      piece_poly(i, ki, ta, ci);
      piece_poly(j, kj, ta, cj);
      for (int k = 0; k < 4; k++)
        for (int d = 0; d < 3; d++) p[k][d] = ci[k][d] - cj[k][d];
      const double H = tb - ta;
      // far from the vicinity's edge all along: one state
      const double r0 = sqrt(dot3(p[0], p[0]));
      const double move = (sqrt(dot3(p[1], p[1])) +
                           (sqrt(dot3(p[2], p[2])) + sqrt(dot3(p[3], p[3])) * H) * H) * H;
      if (r0 - move > V * (1.0 + 1e-9) || r0 + move < V * (1.0 - 1e-9)) {
        if (!final) state.see(r0 < V);
        if (final) break;
        if (ei <= tb && ki < mi) ki++;
        if (ej <= tb && kj < mj) kj++;
        ta = tb;
        continue;
      }
      double F[7] = {0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
      for (int k = 0; k < 4; k++)
        for (int l = 0; l < 4; l++) F[k + l] += dot3(p[k], p[l]);
      F[0] -= V * V;
      double dF[6], crit[6];
      for (int k = 1; k <= 6; k++) dF[k - 1] = k * F[k];
      const int ncrit = poly_roots(dF, 5, 0.0, H, crit);
      for (int c = 0; c < ncrit; c++) state.see(poly_eval(F, 6, crit[c]) < 0.0);
      if (!final) state.see(poly_eval(F, 6, H) < 0.0);
    }
    if (final) break;
    if (ei <= tb && ki < mi) ki++;
    if (ej <= tb && kj < mj) kj++;
    ta = tb;
  }
  state.see(s1);
  return state.entries;
}

/* ----------------------------------------------------------------------
   the end states of the step (count_passes): the atoms' own (LAMMPS keeps x
   and v contiguous), or with ghosts a copy that their paths from their
   owners complete
------------------------------------------------------------------------- */

void FixNVESubcycle::gather_end_states()
{
  double **x = atom->x;
  double **v = atom->v;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  xend = nlocal > 0 ? x[0] : nullptr;
  vend = nlocal > 0 ? v[0] : nullptr;
  if (comm->nprocs > 1 || atom->nghost > 0) {
    x1.resize(3 * (std::size_t) nall);
    v1.resize(3 * (std::size_t) nall);
    for (int i = 0; i < nlocal; i++)
      for (int d = 0; d < 3; d++) {
        x1[3 * i + d] = x[i][d];
        v1[3 * i + d] = v[i][d];
      }
    comm_mode = COMM_PATH;
    comm->forward_comm(this);
    comm_mode = COMM_STEP;
    xend = x1.data();
    vend = v1.data();
  }
}

/* ----------------------------------------------------------------------
   the squared distance of atoms a and b at the step end
------------------------------------------------------------------------- */

double FixNVESubcycle::end_distsq(int a, int b) const
{
  const double delx = xend[3 * a] - xend[3 * b];
  const double dely = xend[3 * a + 1] - xend[3 * b + 1];
  const double delz = xend[3 * a + 2] - xend[3 * b + 2];
  return delx * delx + dely * dely + delz * delz;
}

/* ----------------------------------------------------------------------
   atoms a and b had `completed` encounters begun and ended within the step
   (renew: and the one at the step end began anew): drawn and counted
------------------------------------------------------------------------- */

void FixNVESubcycle::found_pass(int a, int b, int completed, bool renew)
{
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const bigint step = update->ntimestep;
  double *count = pair->encounter_fix()->count;
  const tagint ta = tag[a], tb = tag[b];
  if (renew) pair->renewed.emplace_back(std::min(ta, tb), std::max(ta, tb));
  // a pair with a ghost is seen on two ranks: counted where the smaller ID is owned
  const bool here = (a < nlocal && b < nlocal) || (a < nlocal ? ta < tb : tb < ta);
  if (!here) return;
  if (renew) stat[RENEWED] += 1.0;
  stat[PASSES] += completed;
  for (int k = 1; k <= completed; k++) {
    count[FixStochasticEncounters::BEGUN] += 1.0;
    if (pair->draw_interaction(ta, tb, step, k))
      count[FixStochasticEncounters::INTERACTING] += 1.0;
  }
}

/* ----------------------------------------------------------------------
   two simple atoms outside the vicinity at the start (squared distance rsq):
   a straight line relative to each other, a pass if its closest approach
   within the step T is inside
------------------------------------------------------------------------- */

void FixNVESubcycle::simple_pass(int a, int b, double rsq, double T)
{
  double *radius = atom->radius;
  tagint *tag = atom->tag;
  if (tag[a] == tag[b]) return;
  const double V = vicinity * (radius[a] + radius[b]);
  const double D = step_path[a] + step_path[b];
  if (rsq >= (V * V + D * D) * (1.0 + 1e-9)) return;
  if (end_distsq(a, b) < V * V) return;    // inside at the end: it entered once
  double P[3], U[3];
  for (int d = 0; d < 3; d++) {
    P[d] = x0[3 * a + d] - x0[3 * b + d];
    U[d] = vel0[3 * a + d] - vel0[3 * b + d];
  }
  const double uu = dot3(U, U);
  if (!(uu > 0.0)) return;
  const double s = -dot3(P, U) / uu;
  if (!(s > 0.0 && s < T)) return;
  double Q[3];
  for (int d = 0; d < 3; d++) Q[d] = P[d] + U[d] * s;
  if (dot3(Q, Q) < V * V) found_pass(a, b, 1, false);
}

/* ----------------------------------------------------------------------
   The encounters that begin and end within the step. The pair style sees the
   pairs inside the vicinity at the step ends only; an encounter whose whole
   stay falls between two of them (a grazing pass: one that touches stays
   longer than a step, which the step check ensures) is found here, on the
   paths the atoms took, and drawn and counted like any other (ordinal k of
   the pair's such encounters in the step). A pair inside at both ends that
   left and came back has a new encounter (renewed, which the pair style
   begins anew). Between knots two atoms of the same acceleration move on a
   straight line relative to each other, so a pair of atoms without knots
   outside at both ends entered and left if its closest approach in the step
   is inside; and both its ends are then within sqrt(V^2 + D^2) of each other
   (D the two step_path), which limits the pairs looked at. Pairs with an
   atom with knots are followed piece by piece (count_entries) if they are
   within V + D at the start. Counted on the rank that owns the atom of the
   smaller ID; the same on every rank count.
------------------------------------------------------------------------- */

void FixNVESubcycle::count_passes(double T)
{
  double *radius = atom->radius;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;

  gather_end_states();
  if (nlocal == 0) return;

  // simple: no knot, the step's parabola of a common acceleration (that of
  // the first local atom; another only makes the atom followed piece by piece)
  const double vmax = vicinity * 2.0 * max_radius;
  const double shell_span = pair->shell_span;
  // two simple atoms farther apart than shell_span: D^2 above shell_span^2 -
  // V^2, so one of them has a step_path above half of that root (fast)
  const double beyond = 0.5 * sqrt(std::max(0.0, shell_span * shell_span - vmax * vmax));
  const double *aref = &acc[0];
  simple.resize(nall);
  fast.clear();
  others.clear();
  double dmax = 0.0;
  for (int i = 0; i < nall; i++) {
    const double *a = &acc[3 * i];
    const bool plain = nknot[i] == 0 && !tail_contact[i] && a[0] == aref[0] &&
        a[1] == aref[1] && a[2] == aref[2];
    simple[i] = plain;
    dmax = std::max(dmax, step_path[i]);
    if (!plain) others.push_back(i);
    else if (step_path[i] > beyond) fast.push_back(i);
  }

  // the pairs just outside the vicinity at the step start (closer than
  // shell_span) and a cell list over the start: from the pair style's pass at
  // the last step end if it made them, else made here
  const std::vector<std::pair<int, int>> *shell = &pair->shell;
  const CellList *grid = &pair->cell_list();
  if (pair->shell_step != update->ntimestep - 1 || pair->shell_nall != nall) {
    pass_cells.build(x0.data(), nall, domain->dimension, shell_span);
    own_shell.clear();
    pass_cells.pairs(shell_span, [&](int a, int b, double rsq) {
      if (a >= nlocal) return;
      const double V = vicinity * (radius[a] + radius[b]);
      if (rsq >= V * V) own_shell.emplace_back(a, b);
    });
    shell = &own_shell;
    grid = &pass_cells;
  }

  for (const auto &pr : *shell)
    if (simple[pr.first] && simple[pr.second])
      simple_pass(pr.first, pr.second, start_distsq(pr.first, pr.second), T);
  // two simple atoms farther apart than shell_span: the fast one looks for
  // them (each pair once)
  const double shellsq = shell_span * shell_span;
  for (int a : fast) {
    const double search_a = sqrt(vmax * vmax + (step_path[a] + dmax) * (step_path[a] + dmax));
    grid->visit_within(a, search_a, [&](int b, double rsq) {
      if (rsq < shellsq) return;    // in the shell list
      if (!simple[b] || (a >= nlocal && b >= nlocal)) return;
      if (step_path[b] > beyond && b < a) return;
      simple_pass(a, b, rsq, T);
    });
  }

  // an atom with knots (or another acceleration): piece by piece with every
  // atom within reach, each pair once
  for (int i : others) {
    grid->visit_within(i, (vmax + step_path[i] + dmax) * 1.001, [&](int j, double rsq) {
      if (i >= nlocal && j >= nlocal) return;
      if (!simple[j] && j < i) return;
      if (tag[i] == tag[j]) return;
      const double V = vicinity * (radius[i] + radius[j]);
      const double D = step_path[i] + step_path[j];
      const double lim = (V + D) * 1.001;
      if (rsq >= lim * lim) return;
      // inside all along: no entry
      const double deep = V - D * 1.001;
      if (deep > 0.0 && rsq < deep * deep && end_distsq(i, j) < V * V) return;
      const bool s0 = rsq < V * V, s1 = end_distsq(i, j) < V * V;
      const int entries = count_entries(i, j, V, s0, s1, T);
      const int completed = s1 ? std::max(entries - 1, 0) : entries;
      found_pass(i, j, completed, s0 && s1 && entries >= 1);
    });
  }
}
