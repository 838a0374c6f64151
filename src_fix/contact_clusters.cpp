/* ----------------------------------------------------------------------
   The contact clusters of fix nve/subcycle. See contact_clusters.h and
   doc/fix_nve_subcycle.md.
------------------------------------------------------------------------- */

#include "contact_clusters.h"

#include "contact_math.h"
#include "fix_nve_subcycle.h"
#include "pair_harmonic_stochastic.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "update.h"

#include <algorithm>
#include <cmath>

using namespace LAMMPS_NS;
using namespace contact_math;

// interacting encounters one atom may have at once
static constexpr int MAXPARTNER = PartnerTable::MAX;
// the search ahead tries every seeker against every reacher up to this many
// pairs (a few microseconds); beyond, it builds a cell list
static constexpr std::size_t BRUTE_FORCE_PAIRS = 1024;

ContactClusters::ContactClusters(FixNVESubcycle &fix) :
    fix(fix), atom(fix.atom), domain(fix.domain), comm(fix.comm), update(fix.update),
    error(fix.error), world(fix.world), pair(fix.pair), partners(fix.partners),
    partners_indexed(fix.partners_indexed), vicinity(fix.vicinity), min_radius(fix.min_radius),
    max_radius(fix.max_radius), moved(fix.moved), travel_max(fix.travel_max), vel(fix.vel),
    acc(fix.acc), x0(fix.x0), travel(fix.travel), deviation(fix.deviation),
    span_path(fix.span_path), search_travel(fix.search_travel),
    search_travel_before(fix.search_travel_before)
{
}

/* ---------------------------------------------------------------------- */

int ContactClusters::find(int i)
{
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

void ContactClusters::unite(int i, int j)
{
  i = find(i);
  j = find(j);
  if (i == j) return;
  // the root is the atom of smaller ID, whatever the rank
  if (atom->tag[j] < atom->tag[i]) std::swap(i, j);
  parent[j] = i;
}

/* ----------------------------------------------------------------------
   smallest distance of atoms i and j over [0, T] in free flight (the
   relative motion is a line; a relative acceleration is bounded away)
------------------------------------------------------------------------- */

double ContactClusters::min_free_distance(int i, int j, double T) const
{
  double **x = atom->x;
  double p[3], u[3], w[3];
  for (int d = 0; d < 3; d++) {
    p[d] = x[i][d] - x[j][d];
    u[d] = vel[3 * i + d] - vel[3 * j + d];
    w[d] = acc[3 * i + d] - acc[3 * j + d];
  }
  const double A = dot3(u, u);
  double s = 0.0;
  if (A > 0.0) s = std::min(T, std::max(0.0, -dot3(p, u) / A));
  double q[3];
  for (int d = 0; d < 3; d++) q[d] = p[d] + u[d] * s;
  return sqrt(dot3(q, q)) - 0.5 * sqrt(dot3(w, w)) * T * T;
}

/* ----------------------------------------------------------------------
   the joining test: atoms i and j (contact distance R, squared distance
   distsq at the span start) may touch within T if they are closer than R
   plus their travel bounds and their free-flight distance comes below R plus
   their deviations. The free-flight distance is at least
   the distance less span_path_i + span_path_j, so a pair farther apart than that (and
   a margin for round-off) cannot, and its free-flight distance is computed
   (into dmin, NaN until then) only once it might.
------------------------------------------------------------------------- */

bool ContactClusters::may_touch(int i, int j, double R, double distsq, double T,
                                double &dmin) const
{
  // each moves by at most its travel bound
  const double near = (R + travel[i] + travel[j]) * (1.0 + 1e-9);
  if (distsq >= near * near) return false;
  const double limit = R + deviation[i] + deviation[j];
  const double bound = limit * (1.0 + 1e-9) + span_path[i] + span_path[j];
  if (distsq >= bound * bound) return false;
  if (std::isnan(dmin)) dmin = min_free_distance(i, j, T);
  return dmin < limit;
}

/* ----------------------------------------------------------------------
   the contact clusters of the step: the least set of joined pairs that is
   closed under "may touch" (the first nclusters of clusters, members sorted
   by ID). Only the interacting pairs are looked at: those of the pair
   style's encounters and those drawn ahead (draw_ahead), each pair's
   free-flight distance computed once; the union-find roots are the smallest
   IDs, so the clusters do not depend on the order of the atoms or ranks.
   The search ahead assumes a bound on each atom's travel; if a cluster
   member's travel exceeds it, the bound is raised and the step's
   clusters are built again (the clusters do not depend on the bound, only
   the work does).
------------------------------------------------------------------------- */

void ContactClusters::build(double dt)
{
  double **x = atom->x;
  double *radius = atom->radius;
  tagint *tag = atom->tag;
  const int nall = atom->nlocal + atom->nghost;

  parent.resize(nall);
  missing.assign(nall, 0.0);
  root_of.resize(nall);
  // first guess: the travel of free flight (a cluster member's travel is raised)
  search_travel = travel;

  involved.assign(nall, 0);
  slot.assign(nall, -1);
  nclusters = 0;
  joinable.clear();
  ntested = 0;
  for (int i = 0; i < nall; i++) parent[i] = i;
  // the partners' indices, and each interacting pair once (from its smaller ID)
  // as a candidate
  for (int i = 0; i < nall; i++) {
    const int np = partners.count[i];
    if (np == 0) continue;
    const tagint *ptags = &partners.tag[(std::size_t) i * MAXPARTNER];
    int *pindex = &partners.index[(std::size_t) i * MAXPARTNER];
    // a local atom's partners were indexed by the pair style's pass
    const bool indexed = partners_indexed && i < atom->nlocal;
    for (int k = 0; k < np; k++) {
      int j = indexed ? pindex[k] : atom->map(ptags[k]);
      if (j >= 0 && atom->sametag[j] >= 0) j = domain->closest_image(i, j);
      pindex[k] = j;
      if (j < 0) {
        missing[i] = INFINITY;
        continue;
      }
      if (tag[j] < tag[i]) continue;
      double del[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
      joinable.push_back({i, j, radius[i] + radius[j], NAN, dot3(del, del)});
      involved[i] = involved[j] = 1;
    }
  }
  draw_ahead(nullptr);
  for (int attempt = 0; !joinable.empty(); attempt++) {
    if (attempt > 100) error->one(FLERR, "Fix nve/subcycle: the search ahead did not settle");
    // the involved atoms in ascending index (a store per atom, no branch)
    involved_atoms.resize(nall);
    int ninvolved = 0;
    for (int i = 0; i < nall; i++) {
      involved_atoms[ninvolved] = i;
      ninvolved += involved[i] ? 1 : 0;
    }
    involved_atoms.resize(ninvolved);
    close(dt);
    // the search covered every pair that could join if no atom's travel
    // exceeds its bound; else the atoms that exceed it search again
    // with a larger one, and the closure goes on from where it stands (it is
    // monotone, so it still ends at the least closed set)
    raised.clear();
    for (int i : involved_atoms) {
      if (travel[i] > search_travel[i]) raised.push_back(i);
    }
    if (raised.empty()) break;
    search_travel_before = search_travel;
    for (int i : raised) search_travel[i] = 1.1 * travel[i];
    draw_ahead(&raised);
  }
  // the largest travel bound of all atoms (every rank takes part, also one
  // without ghosts): the ghost check below and the halving of wide clusters
  double tmax = 0.0;
  for (int i = 0; i < atom->nlocal; i++) tmax = std::max(tmax, travel[i]);
  travel_max = tmax;
  if (comm->nprocs > 1) MPI_Allreduce(&tmax, &travel_max, 1, MPI_DOUBLE, MPI_MAX, world);
  // a ghost member of a cluster whose partners may lie beyond the ghost region:
  // its joining pairs are closer than r_i + r_j + T_i + T_j (T_j at most the
  // largest travel bound for an atom not on this rank)
  if (atom->nghost > 0 || comm->nprocs > 1) {
    for (int i = atom->nlocal; i < nall; i++) {
      const double range = 2.0 * max_radius + travel[i] + travel_max;
      for (int d = 0; d < domain->dimension; d++) {
        const double out = std::max(domain->sublo[d] - x[i][d], x[i][d] - domain->subhi[d]);
        if (out > comm->cutghost[d] - range) missing[i] = std::max(missing[i], out + range);
      }
    }
  }
}

/* ----------------------------------------------------------------------
   the search ahead: the pairs outside the vicinity at the step start (so
   without an encounter of the pair style) that may come closer than
   r_i + r_j + A_i + A_j within the span (A = search_travel). Their encounter would begin
   within the step, and the pair style would see it begin at the step end:
   their decision is draw_interaction at the step end's number, drawn now.
   Those drawn to interact are candidates to join a cluster.
   Such a pair is at least F (r_i + r_j) apart at the step start and each atom
   has moved by s_i since, so A_i + s_i + A_j + s_j > (F - 1)(r_i + r_j)
   >= 2 (F - 1) r_min: one of the two has A + s above (F - 1) r_min. Only
   these seekers search, and only among the atoms whose A + s reaches
   the rest (the reachers; all pairs of the two sets, or a cell list of cells
   of the vicinity's size over all atoms, ghosts too, if they are many); at
   the paper's step there are no seekers in most steps.
   from = nullptr: every pair; else the pairs of the atoms in *from that have
   become candidates since their bound was search_travel_before.
------------------------------------------------------------------------- */

void ContactClusters::draw_ahead(const std::vector<int> *from)
{
  double **x = atom->x;
  const int nall = atom->nlocal + atom->nghost;
  if (nall < 2) return;

  double amax = 0.0;
  for (int i = 0; i < nall; i++) amax = std::max(amax, search_travel[i]);
  // a pair to draw has A + s of its two atoms above (F - 1)(r_i + r_j),
  // at least `full` (less a margin for round-off)
  const double full = (vicinity - 1.0) * 2.0 * min_radius * (1.0 - 1e-6);

  if (!from) {
    // the seekers: A + distance from the step start above (F - 1) r_min.
    // A span that begins at the step start has s = 0: no seeker if no two
    // bounds together reach `full`
    cells_built = 0;
    seekers.clear();
    smax = 0.0;
    if (moved) {
      double s2 = 0.0;
      for (int i = 0; i < nall; i++) {
        const double *p = &x0[3 * (std::size_t) i];
        const double del[3] = {x[i][0] - p[0], x[i][1] - p[1], x[i][2] - p[2]};
        s2 = std::max(s2, dot3(del, del));
      }
      smax = sqrt(s2);
    }
    if (2.0 * (amax + smax) <= full) return;
    const double threshold = 0.5 * full;
    seeker.assign(nall, 0);
    for (int i = 0; i < nall; i++) {
      // A + s > threshold, without a square root where it is decided without
      const double *p = &x0[3 * (std::size_t) i];
      const double del[3] = {x[i][0] - p[0], x[i][1] - p[1], x[i][2] - p[2]};
      const double short_of = threshold - search_travel[i];
      if (short_of < 0.0 || dot3(del, del) > short_of * short_of) {
        seeker[i] = 1;
        seekers.push_back(i);
      }
    }
    if (seekers.empty()) return;
    search_from_seekers(full, amax, from);
    return;
  }

  // searching again: the pairs of the raised atoms that can have one to draw
  // (their A + s and another atom's reach `full`), each found by the
  // searching atom of the smaller index if both search
  seekers.clear();
  for (int i : *from)
    if (search_travel[i] + smax + amax + smax > full) seekers.push_back(i);
  if (seekers.empty()) return;
  seeker.assign(nall, 0);
  for (int i : seekers) seeker[i] = 1;
  search_from_seekers(full, amax, from);
}

/* ----------------------------------------------------------------------
   s_i: the distance atom i has moved since the step start (0 in a span
   that begins there)
------------------------------------------------------------------------- */

double ContactClusters::moved_by(int i) const
{
  double **x = atom->x;
  if (!moved) return 0.0;
  const double *p = &x0[3 * (std::size_t) i];
  const double del[3] = {x[i][0] - p[0], x[i][1] - p[1], x[i][2] - p[2]};
  return sqrt(dot3(del, del));
}

/* ----------------------------------------------------------------------
   the search's cell list over all atoms, cells of the vicinity's size
------------------------------------------------------------------------- */

void ContactClusters::build_cells()
{
  cells_built = 1;
  cells.build(atom->x, atom->nlocal + atom->nghost, domain->dimension,
              vicinity * 2.0 * max_radius);
}

/* ----------------------------------------------------------------------
   a pair outside the vicinity within the bound (and, searching again,
   from != nullptr, not within the bound before), drawn to interact: a
   candidate
------------------------------------------------------------------------- */

void ContactClusters::candidate(int i, int j, const std::vector<int> *from)
{
  double **x = atom->x;
  double *radius = atom->radius;
  tagint *tag = atom->tag;
  const bigint step = update->ntimestep;
  const double *_noalias const searched = search_travel.data();
  // within the bound now, outside the vicinity at the step start
  const double delx = x[i][0] - x[j][0];
  const double dely = x[i][1] - x[j][1];
  const double delz = x[i][2] - x[j][2];
  const double rsq = delx * delx + dely * dely + delz * delz;
  const double radsum = radius[i] + radius[j];
  const double lim = radsum + searched[i] + searched[j];
  if (rsq >= lim * lim) return;
  const double vdist = vicinity * radsum;
  if (fix.start_distsq(i, j) < vdist * vdist) return;
  if (from) {
    const double before = radsum + search_travel_before[i] + search_travel_before[j];
    if (rsq < before * before) return;    // found already
  }
  if (!pair->draw_interaction(tag[i], tag[j], step)) return;
  joinable.push_back({i, j, radsum, NAN, rsq});
  involved[i] = involved[j] = 1;
}

/* ----------------------------------------------------------------------
   the pairs of the seekers: the other atom j of such a pair has A + s
   above full less the seeker's, so only these "reachers" can be one. They
   are few (the fast atoms and the raised cluster members): every seeker is
   tried against every reacher, each pair once (from the seeker of the
   smaller index if both seek); with many, through a cell list (amax: the
   largest A)
------------------------------------------------------------------------- */

void ContactClusters::search_from_seekers(double full, double amax,
                                          const std::vector<int> *from)
{
  const int nall = atom->nlocal + atom->nghost;
  const double *_noalias const searched = search_travel.data();
  double most = 0.0;    // the largest A + s of a seeker
  for (int i : seekers) most = std::max(most, searched[i] + moved_by(i));
  const double need = full - most;
  reachers.clear();
  for (int j = 0; j < nall; j++)
    if (searched[j] + moved_by(j) > need) reachers.push_back(j);
  if (seekers.size() * reachers.size() <= BRUTE_FORCE_PAIRS) {
    for (int i : seekers)
      for (int j : reachers) {
        if (j == i || (seeker[j] && j < i)) continue;
        candidate(i, j, from);
      }
    return;
  }
  if (!cells_built) build_cells();
  for (int i : seekers)
    cells.visit(i, 2.0 * max_radius + searched[i] + amax, [&](int j) {
      if (seeker[j] && j < i) return;
      candidate(i, j, from);
    });
}

/* ----------------------------------------------------------------------
   the closure of build: join the candidate pairs that may touch,
   with each member's deviation and travel bounded from its cluster's
   energy, until no pair joins. A pair's test depends only on the bounds of
   its two atoms, so after the first pass only the pairs of atoms whose bounds
   grew (and candidates added since the last call) are tested again; and the
   bounds depend only on the clusters, so a pass that joins nothing ends it.
------------------------------------------------------------------------- */

void ContactClusters::close(double dt)
{
  double **x = atom->x;
  double *rmass = atom->rmass;
  double *radius = atom->radius;
  tagint *tag = atom->tag;

  grown.resize(atom->nlocal + atom->nghost, 0);
  for (int pass = 0; pass < 1000; pass++) {
    bool joined = false;
    const int ncand = joinable.size();
    for (int k = 0; k < ncand; k++) {
      auto &c = joinable[k];
      if (k < ntested && !grown[c.i] && !grown[c.j]) continue;
      if (find(c.i) == find(c.j)) continue;
      if (may_touch(c.i, c.j, c.R, c.distsq, dt, c.dmin)) {
        unite(c.i, c.j);
        joined = true;
      }
    }
    ntested = ncand;
    for (int i : grown_atoms) grown[i] = 0;
    grown_atoms.clear();
    if (!joined) return;

    // the clusters of this pass, in the order of their first non-root member
    for (int c = 0; c < nclusters; c++)    // forget the roots of the last pass
      for (int i : clusters[c]) slot[root_of[i]] = -1;
    nclusters = 0;
    for (int i : involved_atoms) {
      const int r = find(i);
      root_of[i] = r;
      if (r == i) continue;
      if (slot[r] < 0) {
        slot[r] = nclusters;
        if ((int) clusters.size() <= nclusters) clusters.emplace_back();
        clusters[nclusters].clear();
        clusters[nclusters].push_back(r);
        nclusters++;
      }
      clusters[slot[r]].push_back(i);
    }
    // the deviation and travel of a cluster member, from the cluster's energy
    for (int c = 0; c < nclusters; c++) {
      auto &members = clusters[c];
      std::sort(members.begin(), members.end(), [&](int p, int q) { return tag[p] < tag[q]; });
      double energy = 0.0;
      for (int i : members) energy += 0.5 * rmass[i] * dot3(&vel[3 * i], &vel[3 * i]);
      for (int i : members) {
        const int *pindex = &partners.index[(std::size_t) i * MAXPARTNER];
        for (int k = 0; k < partners.count[i]; k++) {
          const int j = pindex[k];
          if (j < 0 || tag[j] < tag[i] || root_of[j] != root_of[i]) continue;
          double del[3] = {x[i][0] - x[j][0], x[i][1] - x[j][1], x[i][2] - x[j][2]};
          const double overlap = radius[i] + radius[j] - sqrt(dot3(del, del));
          if (overlap > 0.0)
            energy += 0.5 * pair->stiffness(atom->type[i], atom->type[j]) * overlap * overlap;
        }
      }
      // work of the external forces over the step, bounded with a speed cap
      double work_bound = 0.0;
      for (int i : members) {
        const double a = sqrt(dot3(&acc[3 * i], &acc[3 * i]));
        const double speed = sqrt(dot3(&vel[3 * i], &vel[3 * i]));
        work_bound += rmass[i] * a * dt * (speed + sqrt(2.0 * energy / rmass[i]) + a * dt);
      }
      energy += 2.0 * work_bound;
      for (int i : members) {
        const double a = sqrt(dot3(&acc[3 * i], &acc[3 * i]));
        const double speed = sqrt(dot3(&vel[3 * i], &vel[3 * i]));
        const double cap = sqrt(2.0 * energy / rmass[i]);
        const double bound = (cap + speed + a * dt) * dt * (1.0 + 1e-9);
        // the speed stays below the cap (a wall hit keeps it)
        const double move = cap * dt * (1.0 + 1e-9);
        bool grew = false;
        if (bound > deviation[i]) deviation[i] = bound, grew = true;
        if (move > travel[i]) travel[i] = move, grew = true;
        if (grew && !grown[i]) {
          grown[i] = 1;
          grown_atoms.push_back(i);
        }
      }
    }
    if (grown_atoms.empty()) return;
    if (pass == 999) error->one(FLERR, "Fix nve/subcycle: the contact clusters did not settle");
  }
}

/* ---------------------------------------------------------------------- */

double ContactClusters::memory_usage() const
{
  double bytes = cells.memory_usage();
  bytes += (double) (parent.capacity() + root_of.capacity() + slot.capacity() +
                     involved_atoms.capacity()) * sizeof(int);
  bytes += (double) (missing.capacity() + involved.capacity());
  bytes += (double) joinable.capacity() * sizeof(Candidate);
  for (const auto &c : clusters) bytes += (double) c.capacity() * sizeof(int);
  return bytes;
}
