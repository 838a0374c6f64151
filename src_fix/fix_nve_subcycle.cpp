/* ----------------------------------------------------------------------
   Fix nve/subcycle. See fix_nve_subcycle.h and doc/fix_nve_subcycle.md.

   One step dt, for every atom:
   1. Atoms in no contact move on their exact parabola under the constant
      acceleration f/m of the step start (fix gravity); a wall is hit at the
      exact root of a quadratic and the velocity reflected there.
   2. Atoms that may touch during the step are grouped into clusters: a pair
      of an interacting encounter joins a cluster if its free-flight distance
      can come below r_i + r_j plus what each atom may deviate from free
      flight (bounded from the cluster's energy), repeated until no pair
      joins. A cluster jumps analytically from event to event (contact entry,
      wall) while no pair overlaps, and takes RK4 sub-steps of t_c / N while
      one does, each exit, entry and wall time located on the RK4 step.
   Pairs outside the vicinity at the step start cannot touch within it: the
   fix checks every step that 2 x (largest path of an atom) stays below the
   encounter margin (F - 1)(r_i + r_j), so the pair style always draws the
   decision before the contact.
   3. After the step, the encounters that began and ended within it (and the
      pairs that left the vicinity and came back) are found on the atoms'
      paths and counted (count_passes).

   The parts: this file holds the step, its spans (halved where clusters
   grow too large) and the free flight; contact_clusters.cpp the clustering
   and the search ahead (2.); cluster_integrator.cpp the integration of one
   cluster (2.); contact_math.cpp its pure mathematics (roots, the orbit of a
   binary contact); fix_nve_subcycle_passes.cpp the pass counting (3.).
------------------------------------------------------------------------- */

#include "fix_nve_subcycle.h"

#include "cluster_integrator.h"
#include "contact_clusters.h"
#include "contact_math.h"

#include "fix_stochastic_encounters.h"
#include "fix_wall_impulse.h"
#include "pair_harmonic_stochastic.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "modify.h"
#include "neighbor.h"
#include "update.h"

#include <algorithm>
#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

// interacting encounters one atom may have at once (sizes the ghost exchange)
static constexpr int MAXPARTNER = PartnerTable::MAX;
// forward communication per ghost: velocity, acceleration, count, partner IDs;
// after the step, its path (count_passes): end position and velocity, path
// bound, the kind of its last piece, the knots (time, position, velocities
// before and after, kind)
static constexpr int FORWARD_STEP = 7 + MAXPARTNER;
static constexpr int FORWARD_PATH = 9 + 11 * FixNVESubcycle::MAX_KNOTS;
static constexpr int FORWARD = FORWARD_STEP > FORWARD_PATH ? FORWARD_STEP : FORWARD_PATH;
// count_passes: the pair style lists the pairs closer than SHELL times the
// vicinity; the faster atoms look for theirs beyond
static constexpr double SHELL = 1.0625;

using namespace contact_math;

/* ----------------------------------------------------------------------
   fix ID group nve/subcycle [substeps N] [binary exact|rk4]
------------------------------------------------------------------------- */

FixNVESubcycle::FixNVESubcycle(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), substeps(200), binary_exact(1), pair(nullptr), walls(nullptr), vicinity(2.0),
    min_radius(0.0), max_radius(0.0), total_step(-1), comm_mode(COMM_STEP), clustering(*this)
{
  if (!atom->radius_flag || !atom->rmass_flag)
    error->all(FLERR,
               "Fix nve/subcycle requires atom attributes radius and rmass (atom_style sphere)");
  if (igroup != 0) error->all(FLERR, "Fix nve/subcycle must be applied to group all, got {}", arg[1]);

  int iarg = 3;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "substeps") == 0) {
      if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "fix nve/subcycle substeps", error);
      substeps = utils::inumeric(FLERR, arg[iarg + 1], false, lmp);
      if (substeps < 4 || substeps > 1000000)
        error->all(FLERR, "Fix nve/subcycle substeps must be in [4, 1000000], got {}",
                   arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "binary") == 0) {
      if (iarg + 2 > narg) utils::missing_cmd_args(FLERR, "fix nve/subcycle binary", error);
      if (strcmp(arg[iarg + 1], "exact") == 0)
        binary_exact = 1;
      else if (strcmp(arg[iarg + 1], "rk4") == 0)
        binary_exact = 0;
      else
        error->all(FLERR, "Fix nve/subcycle binary must be exact or rk4, got {}", arg[iarg + 1]);
      iarg += 2;
    } else {
      error->all(FLERR, "Unknown fix nve/subcycle keyword: {} (allowed: substeps, binary)",
                 arg[iarg]);
    }
  }

  time_integrate = 1;
  vector_flag = 1;
  size_vector = NSTAT;
  global_freq = 1;
  extvector = 0;
  restart_global = 1;
  comm_forward = FORWARD;
  for (int n = 0; n < NSTAT; n++) stat[n] = total[n] = 0.0;

  // clusters are found by atom ID
  if (atom->map_style == Atom::MAP_NONE) {
    atom->map_user = Atom::MAP_YES;
    atom->map_init();
    atom->map_set();
  }
}

/* ---------------------------------------------------------------------- */

// the pair style and the walls look for this fix in their own init(): after
// unfix they act by themselves again
FixNVESubcycle::~FixNVESubcycle() = default;

/* ---------------------------------------------------------------------- */

int FixNVESubcycle::setmask()
{
  return INITIAL_INTEGRATE;
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::init()
{
  for (auto *other : modify->get_fix_list())
    if (other != this && other->time_integrate)
      error->all(FLERR,
                 "Fix nve/subcycle cannot be combined with fix {} ({}), which also integrates "
                 "the atoms: remove one of them",
                 other->id, other->style);

  pair = nullptr;
  if (force->pair) {
    pair = dynamic_cast<PairHarmonicStochastic *>(force->pair);
    if (!pair)
      error->all(FLERR,
                 "Fix nve/subcycle requires pair_style harmonic/stochastic (or no pair style), "
                 "got pair_style {}: its forces would be ignored inside the step",
                 force->pair_style);
    if (!pair->encounter_fix())
      error->all(FLERR, "Fix nve/subcycle requires pair_coeff for pair_style harmonic/stochastic");
    vicinity = pair->vicinity_factor();
    // the pair style's pass fills the local atoms' partners (its init_style,
    // which runs before this, forgets any table it had)
    pair->partners = &partners;
    partners.step = -1;
    if (neighbor->every != 1 || neighbor->delay != 0 || !neighbor->dist_check)
      error->all(FLERR,
                 "Fix nve/subcycle requires neigh_modify every 1 delay 0 check yes, got every {} "
                 "delay {} check {}: the atoms must change ranks and the ghost atoms be renewed "
                 "once an atom has moved half the skin, so that an encounter is seen on the step "
                 "it begins",
                 neighbor->every, neighbor->delay, neighbor->dist_check ? "yes" : "no");
    // a cluster that reaches into the ghost region needs the partners of its
    // ghost members too: two interaction ranges of ghosts
    const double need = 2.0 * (pair->cutforce + neighbor->skin);
    if (comm->cutghostuser < need) comm->cutghostuser = need;
  }

  walls = nullptr;
  const auto wall_fixes = modify->get_fix_by_style("^wall/impulse$");
  if (wall_fixes.size() > 1)
    error->all(FLERR, "Fix nve/subcycle supports one fix wall/impulse, found {}",
               wall_fixes.size());
  for (int d = 0; d < 3; d++) {
    lo[d] = -INFINITY;
    hi[d] = INFINITY;
    lo_face[d] = hi_face[d] = -1;
  }
  if (!wall_fixes.empty()) {
    // the wall fix goes idle by itself while this fix is defined (its init())
    walls = dynamic_cast<FixWallImpulse *>(wall_fixes[0]);
    const auto &planes = walls->planes();
    for (int d = 0; d < 3; d++) {
      lo[d] = planes.lo[d];
      hi[d] = planes.hi[d];
      lo_face[d] = planes.lo_face[d];
      hi_face[d] = planes.hi_face[d];
    }
  }

  double rmin = INFINITY;
  for (int i = 0; i < atom->nlocal; i++) rmin = std::min(rmin, atom->radius[i]);
  MPI_Allreduce(&rmin, &min_radius, 1, MPI_DOUBLE, MPI_MIN, world);
  double rmax = 0.0;
  for (int i = 0; i < atom->nlocal; i++) rmax = std::max(rmax, atom->radius[i]);
  MPI_Allreduce(&rmax, &max_radius, 1, MPI_DOUBLE, MPI_MAX, world);
  if (pair && !(min_radius > 0.0))
    error->all(FLERR, "Fix nve/subcycle requires atoms of positive radius with pair style "
                      "harmonic/stochastic");
  // the pair style's pass lists the pairs just outside the vicinity for
  // count_passes
  if (pair) pair->shell_span = SHELL * vicinity * 2.0 * max_radius;
}


/* ----------------------------------------------------------------------
   the squared distance of atoms i and j at the step start, computed as the
   pair style computes it (its test of the vicinity, on the same numbers)
------------------------------------------------------------------------- */

double FixNVESubcycle::start_distsq(int i, int j) const
{
  const double delx = x0[3 * i] - x0[3 * j];
  const double dely = x0[3 * i + 1] - x0[3 * j + 1];
  const double delz = x0[3 * i + 2] - x0[3 * j + 2];
  return delx * delx + dely * dely + delz * delz;
}


/* ---------------------------------------------------------------------- */

void FixNVESubcycle::initial_integrate(int)
{
  const double dt = update->dt;
  double **x = atom->x;
  double **v = atom->v;
  double **f = atom->f;
  double *rmass = atom->rmass;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;

  // a sphere placed beyond a wall plane is mirrored back by the wall fix, with
  // the signed impulse that keeps the momentum balance exact
  if (walls) walls->reflect_beyond();
  if (pair) {
    pair->carried.clear();
    pair->renewed.clear();
  }

  // resize() keeps the capacity: the per-atom arrays are allocated once
  vel.resize(3 * (std::size_t) nall);
  acc.resize(3 * (std::size_t) nall);
  partners.reserve_atoms(nall);
  // the pair style's pass at the last step end filled the local atoms'
  // partners, with their indices (nothing has renumbered the atoms since);
  // else (its first step, no pair pass) they come from the encounter lists
  partners_indexed = pair && pair->partners == &partners &&
      partners.step == update->ntimestep - 1 && partners.nlocal == nlocal;
  const auto *encounters =
      pair && !partners_indexed ? pair->encounter_fix()->encounters.data() : nullptr;
  for (int i = 0; i < nlocal; i++) {
    if (rmass[i] == 1.0) {    // f / 1 is f exactly, without the divisions
      for (int d = 0; d < 3; d++) {
        vel[3 * i + d] = v[i][d];
        acc[3 * i + d] = f[i][d];
      }
    } else {
      for (int d = 0; d < 3; d++) {
        vel[3 * i + d] = v[i][d];
        acc[3 * i + d] = f[i][d] / rmass[i];
      }
    }
    if (encounters) {
      partners.count[i] = 0;
      for (const auto &e : encounters[i])
        if (e.decision == ENCOUNTER_INTERACT) partners.add(i, e.partner, -1);
    } else if (!pair) {
      partners.count[i] = 0;
    }
    if (partners.count[i] > MAXPARTNER)
      error->one(FLERR, "Fix nve/subcycle: atom {} has {} interacting encounters, more than {}",
                 tag[i], partners.count[i], MAXPARTNER);
  }
  // ghosts need their velocities, accelerations and partners only when a
  // cluster may reach them; without ghosts (one rank, no periodic images)
  // there is nothing to send
  if (comm->nprocs > 1 || atom->nghost > 0) comm->forward_comm(this);

  // the positions at the step start: a pair closer than the vicinity there has
  // an encounter of the pair style for the whole step (draw_ahead)
  x0.resize(3 * (std::size_t) nall);
  for (int i = 0; i < nall; i++)
    for (int d = 0; d < 3; d++) x0[3 * i + d] = x[i][d];
  step_path.assign(nall, 0.0);
  moved = false;
  if (pair) {
    // the paths of the step, for count_passes
    vel0 = vel;
    nknot.assign(nall, 0);
    tail_contact.assign(nall, 0);
    if (knots.size() < (std::size_t) nall * MAX_KNOTS) knots.resize((std::size_t) nall * MAX_KNOTS);
  }
  span_start = 0.0;
  integrate_span(dt, 0);

  if (pair) {
    // every encounter that reaches contact must be inside the vicinity at a
    // step end, where the pair style sees it (and draws its decision, which the
    // search ahead drew for a contact within the step it began): a pair that
    // enters the vicinity, touches and leaves it again travels at least
    // 2 (F - 1)(r_i + r_j) relative to each other, and a pair crossing the
    // vicinity head-on 2 F (r_i + r_j). Checked on the paths the atoms
    // actually took (step_path, summed by the integration), so that the run stops
    // on the step that could miss one
    double local_path = 0.0, largest = 0.0;
    for (int i = 0; i < nlocal; i++) local_path = std::max(local_path, step_path[i]);
    MPI_Allreduce(&local_path, &largest, 1, MPI_DOUBLE, MPI_MAX, world);
    const double margin = std::min(vicinity, 2.0 * (vicinity - 1.0)) * 2.0 * min_radius;
    const double ratio = 2.0 * largest / margin;
    stat[SAFETY] = std::max(stat[SAFETY], ratio);
    if (ratio >= 1.0)
      error->all(FLERR,
                 "Fix nve/subcycle: timestep {} too large for encounter detection: an atom may "
                 "move {:.6g} in one step, more than half of min(F, 2 (F - 1)) (r_i + r_j) = "
                 "{:.6g} (an encounter could begin, touch and end between two step ends); use "
                 "a timestep below {:.6g}",
                 dt, largest, margin, dt / ratio);
    count_passes(dt);
  }
}

/* ----------------------------------------------------------------------
   one span of length h of the step (the whole step, or a half of a span
   whose clusters grew too large): the span's bounds, clusters, their integration
   and the free flight of the other atoms
------------------------------------------------------------------------- */

void FixNVESubcycle::integrate_span(double h, int depth)
{
  const int nlocal = atom->nlocal;
  span_bounds(h);
  clustering.nclusters = 0;
  if (pair) clustering.build(h);

  // a cluster of more than SPLIT_SIZE atoms costs more than halving the span:
  // the deviation bounds, and with them the clusters, shrink with the span.
  // So does a cluster too wide for the ghost cutoff: its members lie within
  // its diameter of an owned one, and an atom that could join a member lies
  // within 2 r_max + T_i + T_max of it (its interacting partners within the
  // vicinity), so diameter plus the larger of the two below the ghost cutoff
  // keeps every member's partners among the ghosts.
  // Both are properties of the clusters, not of the ranks (T_max is the
  // largest travel bound of all atoms): one rank and many split alike.
  // Decided from the clusters with an atom of this rank (the same on every
  // rank that has one), the largest over all ranks.
  if (pair && depth < MAX_SPLIT && needs_halving()) {
    halve_span(h, depth);
    return;
  }
  if (pair) pair->carried.clear();
  integrate_atoms(h);
  for (int i = 0; i < nlocal; i++) step_path[i] += span_path[i];
}

/* ----------------------------------------------------------------------
   span_path, travel and deviation of each atom over a span of length h,
   before its integration
------------------------------------------------------------------------- */

void FixNVESubcycle::span_bounds(double h)
{
  double **x = atom->x;
  double *radius = atom->radius;
  int *mask = atom->mask;
  const int nall = atom->nlocal + atom->nghost;
  const int ndim = domain->dimension;
  const int wallbit = walls ? walls->groupbit : 0;

  span_path.assign(nall, 0.0);
  deviation.assign(nall, 0.0);
  travel.resize(nall);
  for (int i = 0; i < nall; i++) {
    const double speed = sqrt(dot3(&vel[3 * i], &vel[3 * i]));
    const double a = sqrt(dot3(&acc[3 * i], &acc[3 * i]));
    span_path[i] = speed * h + 0.5 * a * h * h;
    // a wall hit keeps the speed, so the path bounds the distance moved (travel)
    travel[i] = span_path[i];
    if (walls && (mask[i] & wallbit)) {
      for (int d = 0; d < ndim; d++) {
        const double gap = std::min(x[i][d] - (lo[d] + radius[i]), (hi[d] - radius[i]) - x[i][d]);
        // a reflection moves the sphere off its parabola by at most twice its path
        // after the first hit, which comes after a path of at least the gap
        const double flight = (speed + a * h) * h;
        if (gap <= span_path[i])
          deviation[i] = std::max(deviation[i], 2.0 * (flight - std::max(gap, 0.0)));
      }
    }
  }
}

/* ----------------------------------------------------------------------
   whether the span's clusters are too large or too wide (integrate_span)
------------------------------------------------------------------------- */

bool FixNVESubcycle::needs_halving()
{
  double **x = atom->x;
  const int nlocal = atom->nlocal;
  const int ndim = domain->dimension;
  const auto &clusters = clustering.clusters;
  const int nclusters = clustering.nclusters;
  double local[2] = {0.0, 0.0};    // the largest cluster, its widest reach
  for (int c = 0; c < nclusters; c++) {
    bool owned = false;
    for (int i : clusters[c]) owned = owned || i < nlocal;
    if (!owned) continue;
    local[0] = std::max(local[0], (double) clusters[c].size());
    double lo3[3] = {INFINITY, INFINITY, INFINITY}, hi3[3] = {-INFINITY, -INFINITY, -INFINITY};
    double tc = 0.0;
    for (int i : clusters[c]) {
      for (int d = 0; d < 3; d++) {
        lo3[d] = std::min(lo3[d], x[i][d]);
        hi3[d] = std::max(hi3[d], x[i][d]);
      }
      tc = std::max(tc, travel[i]);
    }
    double diag[3];
    for (int d = 0; d < 3; d++) diag[d] = hi3[d] - lo3[d];
    // (a member's interacting partners, which must be present too, lie inside
    // the vicinity)
    // (travel_max: the largest travel of all atoms, from ContactClusters::build)
    const double range =
        std::max(vicinity * 2.0 * max_radius, 2.0 * max_radius + tc + travel_max);
    local[1] = std::max(local[1], sqrt(dot3(diag, diag)) + range);
  }
  double all[2] = {local[0], local[1]};
  if (comm->nprocs > 1) MPI_Allreduce(local, all, 2, MPI_DOUBLE, MPI_MAX, world);
  double ghost = comm->cutghost[0];
  for (int d = 1; d < ndim; d++) ghost = std::min(ghost, comm->cutghost[d]);
  return all[0] > SPLIT_SIZE || all[1] > ghost;
}

/* ----------------------------------------------------------------------
   the span of length h as two halves, each clustered anew
------------------------------------------------------------------------- */

void FixNVESubcycle::halve_span(double h, int depth)
{
  const int nlocal = atom->nlocal;
  stat[SPLITS] += comm->me == 0 ? 1.0 : 0.0;
  integrate_span(0.5 * h, depth + 1);
  moved = true;
  // the second half starts from the first's end: the velocities of the
  // local atoms, and the positions and velocities of the ghosts
  for (int i = 0; i < nlocal; i++)
    for (int d = 0; d < 3; d++) vel[3 * i + d] = atom->v[i][d];
  if (comm->nprocs > 1 || atom->nghost > 0) {
    comm_mode = COMM_STATE;
    comm->forward_comm(this, 6);
    comm_mode = COMM_STEP;
  }
  span_start += 0.5 * h;
  integrate_span(0.5 * h, depth + 1);
  span_start -= 0.5 * h;
}

/* ----------------------------------------------------------------------
   the clusters this rank owns a member of, then the free atoms, over h
------------------------------------------------------------------------- */

void FixNVESubcycle::integrate_atoms(double h)
{
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int ndim = domain->dimension;
  auto &clusters = clustering.clusters;
  const int nclusters = clustering.nclusters;
  const auto &missing = clustering.missing;
  in_cluster.assign(nall, 0);
  for (int c = 0; c < nclusters; c++) {
    auto &members = clusters[c];
    bool owned = false;
    for (int i : members) {
      in_cluster[i] = 1;
      if (i < nlocal) owned = true;
    }
    if (!owned) continue;
    for (int i : members)
      if (missing[i] > 0.0)
        error->one(FLERR,
                   "Fix nve/subcycle: a contact cluster with atom {} reaches beyond the ghost "
                   "atoms of this rank (it needs a ghost cutoff of {:.4g}, the cutoff is {:.4g}); "
                   "enlarge comm_modify cutoff",
                   tag[i], missing[i], comm->cutghost[0]);
    const bool binary = members.size() == 2;
    if (ndim == 2)
      binary ? ClusterIntegrator<2, 2>(*this, members, h).run()
             : ClusterIntegrator<2, 0>(*this, members, h).run();
    else
      binary ? ClusterIntegrator<3, 2>(*this, members, h).run()
             : ClusterIntegrator<3, 0>(*this, members, h).run();
  }
  for (int i = 0; i < nlocal; i++)
    if (!in_cluster[i]) {
      integrate_free(i, h);
      if (pair) tail_contact[i] = 0;
    }
}


/* ----------------------------------------------------------------------
   the first wall plane a sphere of radius rad at x (velocity u, acceleration
   a) reaches within rest on its parabola, among the planes `may` allows
   (2 flags per dimension, lower then upper); INFINITY and dim = -1 if none
------------------------------------------------------------------------- */

double FixNVESubcycle::next_wall(const double *x, const double *u, const double *a, double rad,
                                 double rest, const int *may, int &dim, int &side) const
{
  double s = INFINITY;
  dim = -1;
  side = 0;
  for (int d = 0; d < domain->dimension; d++) {
    if (lo_face[d] >= 0 && may[2 * d]) {
      const double sl = first_descent(x[d] - (lo[d] + rad), u[d], 0.5 * a[d], rest);
      if (sl < s) s = sl, dim = d, side = -1;
    }
    if (hi_face[d] >= 0 && may[2 * d + 1]) {
      const double sh = first_descent((hi[d] - rad) - x[d], -u[d], -0.5 * a[d], rest);
      if (sh < s) s = sh, dim = d, side = 1;
    }
  }
  return s;
}

/* ----------------------------------------------------------------------
   whether a face of the walls is within span of the centre x (per dimension)
------------------------------------------------------------------------- */

bool FixNVESubcycle::near_wall(const double *x, double span) const
{
  for (int d = 0; d < domain->dimension; d++)
    if ((lo_face[d] >= 0 && x[d] - lo[d] <= span) || (hi_face[d] >= 0 && hi[d] - x[d] <= span))
      return true;
  return false;
}

/* ----------------------------------------------------------------------
   exact free flight of local atom i over T, with its wall hits
------------------------------------------------------------------------- */

void FixNVESubcycle::integrate_free(int i, double T)
{
  double *x = atom->x[i];
  double *v = atom->v[i];
  double *u = &vel[3 * i];
  const double *a = &acc[3 * i];
  const double rad = atom->radius[i];
  const double m = atom->rmass[i];
  const int ndim = domain->dimension;
  const bool walled = walls && (atom->mask[i] & walls->groupbit);

  const double path_bound = span_path[i];
  if (!walled || !near_wall(x, rad + path_bound)) {
    // no plane within reach: the whole step on the parabola (what the loop below
    // does when next_wall finds nothing)
    for (int d = 0; d < 3; d++) {
      x[d] += (u[d] + 0.5 * a[d] * T) * T;
      u[d] += a[d] * T;
      v[d] = u[d];
    }
    return;
  }
  double t = 0.0;
  for (int hit = 0;; hit++) {
    const double rest = T - t;
    // a plane farther than the span_path of the span cannot be reached
    int may[6] = {0, 0, 0, 0, 0, 0};
    if (walled)
      for (int d = 0; d < ndim; d++) {
        may[2 * d] = x[d] - lo[d] <= rad + path_bound;
        may[2 * d + 1] = hi[d] - x[d] <= rad + path_bound;
      }
    int dim, side;
    const double s = next_wall(x, u, a, rad, rest, may, dim, side);
    const double step = (dim < 0) ? rest : s;
    for (int d = 0; d < 3; d++) {
      x[d] += (u[d] + 0.5 * a[d] * step) * step;
      u[d] += a[d] * step;
    }
    if (dim < 0) break;
    x[dim] = (side < 0) ? lo[dim] + rad : hi[dim] - rad;
    walls->record_hit(side < 0 ? lo_face[dim] : hi_face[dim], 2.0 * m * fabs(u[dim]));
    double uin[3] = {u[0], u[1], u[2]};
    u[dim] = -u[dim];
    stat[WALL_HITS] += 1.0;
    t += s;
    if (pair) record_knot(i, span_start + t, x, uin, u, 0);
    if (hit > 100000) error->one(FLERR, "Fix nve/subcycle: atom {} hit walls without end", atom->tag[i]);
  }
  for (int d = 0; d < 3; d++) v[d] = u[d];
}



/* ---------------------------------------------------------------------- */

int FixNVESubcycle::pack_forward_comm(int n, int *list, double *buf, int pbc_flag, int *pbc)
{
  int m = 0;
  if (comm_mode == COMM_STATE || comm_mode == COMM_PATH) {
    // positions (shifted as LAMMPS shifts a periodic image) and velocities
    double dx = 0.0, dy = 0.0, dz = 0.0;
    if (pbc_flag) {
      dx = pbc[0] * domain->xprd + pbc[5] * domain->xy + pbc[4] * domain->xz;
      dy = pbc[1] * domain->yprd + pbc[3] * domain->yz;
      dz = pbc[2] * domain->zprd;
    }
    if (comm_mode == COMM_PATH) {
      // the step's path (count_passes), from x1, v1 (a ghost forwarded on has them too)
      const double shift[3] = {dx, dy, dz};
      for (int k = 0; k < n; k++) {
        const int j = list[k];
        for (int d = 0; d < 3; d++) buf[m++] = x1[3 * j + d] + shift[d];
        for (int d = 0; d < 3; d++) buf[m++] = v1[3 * j + d];
        buf[m++] = step_path[j];
        buf[m++] = (double) tail_contact[j];
        buf[m++] = (double) nknot[j];
        for (int q = 0; q < nknot[j]; q++) {
          const Knot &kn = knots[(std::size_t) j * MAX_KNOTS + q];
          buf[m++] = kn.t;
          for (int d = 0; d < 3; d++) buf[m++] = kn.x[d] + shift[d];
          for (int d = 0; d < 3; d++) buf[m++] = kn.vin[d];
          for (int d = 0; d < 3; d++) buf[m++] = kn.vout[d];
          buf[m++] = (double) kn.contact;
        }
      }
      return m;
    }
    for (int k = 0; k < n; k++) {
      const int j = list[k];
      buf[m++] = atom->x[j][0] + dx;
      buf[m++] = atom->x[j][1] + dy;
      buf[m++] = atom->x[j][2] + dz;
      for (int d = 0; d < 3; d++) buf[m++] = atom->v[j][d];
    }
    return m;
  }
  for (int k = 0; k < n; k++) {
    const int j = list[k];
    for (int d = 0; d < 3; d++) buf[m++] = vel[3 * j + d];
    for (int d = 0; d < 3; d++) buf[m++] = acc[3 * j + d];
    const int count = partners.count[j];
    const tagint *ptags = &partners.tag[(std::size_t) j * MAXPARTNER];
    buf[m++] = (double) count;
    for (int p = 0; p < MAXPARTNER; p++) buf[m++] = p < count ? (double) ptags[p] : 0.0;
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::unpack_forward_comm(int n, int first, double *buf)
{
  int m = 0;
  if (comm_mode == COMM_PATH) {
    for (int j = first; j < first + n; j++) {
      for (int d = 0; d < 3; d++) x1[3 * j + d] = buf[m++];
      for (int d = 0; d < 3; d++) v1[3 * j + d] = buf[m++];
      step_path[j] = buf[m++];
      tail_contact[j] = (int) buf[m++];
      nknot[j] = (int) buf[m++];
      for (int q = 0; q < nknot[j]; q++) {
        Knot &kn = knots[(std::size_t) j * MAX_KNOTS + q];
        kn.t = buf[m++];
        for (int d = 0; d < 3; d++) kn.x[d] = buf[m++];
        for (int d = 0; d < 3; d++) kn.vin[d] = buf[m++];
        for (int d = 0; d < 3; d++) kn.vout[d] = buf[m++];
        kn.contact = (int) buf[m++];
      }
    }
    return;
  }
  if (comm_mode == COMM_STATE) {
    for (int j = first; j < first + n; j++) {
      for (int d = 0; d < 3; d++) atom->x[j][d] = buf[m++];
      for (int d = 0; d < 3; d++) {
        atom->v[j][d] = buf[m++];
        vel[3 * j + d] = atom->v[j][d];
      }
    }
    return;
  }
  for (int j = first; j < first + n; j++) {
    for (int d = 0; d < 3; d++) vel[3 * j + d] = buf[m++];
    for (int d = 0; d < 3; d++) acc[3 * j + d] = buf[m++];
    const int count = (int) buf[m++];
    tagint *ptags = &partners.tag[(std::size_t) j * MAXPARTNER];
    partners.count[j] = count;
    for (int p = 0; p < MAXPARTNER; p++) {
      if (p < count) ptags[p] = (tagint) buf[m];
      m++;
    }
  }
}

/* ---------------------------------------------------------------------- */

void FixNVESubcycle::sum_stats()
{
  double sums[NSTAT], maxima[NSTAT];
  MPI_Allreduce(stat, sums, NSTAT, MPI_DOUBLE, MPI_SUM, world);
  MPI_Allreduce(stat, maxima, NSTAT, MPI_DOUBLE, MPI_MAX, world);
  for (int n = 0; n < NSTAT; n++)
    total[n] = (n == LARGEST_CLUSTER || n == PENETRATION || n == SAFETY) ? maxima[n] : sums[n];
  total_step = update->ntimestep;
}

/* ---------------------------------------------------------------------- */

double FixNVESubcycle::compute_vector(int n)
{
  if (total_step != update->ntimestep) sum_stats();
  return total[n];
}

/* ----------------------------------------------------------------------
   the counts survive a restart (kept on rank 0, so that their sum stays right)
------------------------------------------------------------------------- */

void FixNVESubcycle::write_restart(FILE *fp)
{
  sum_stats();
  if (comm->me == 0) {
    // -NSTAT, then the counters (a file of 11 counters, without [12] and [13],
    // starts with the first, which is >= 0: read as such)
    const double count = -(double) NSTAT;
    int size = (NSTAT + 1) * sizeof(double);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(&count, sizeof(double), 1, fp);
    fwrite(total, sizeof(double), NSTAT, fp);
  }
}

void FixNVESubcycle::restart(char *buf)
{
  auto *list = (double *) buf;
  int stored = 11;
  if (list[0] < 0.0) {
    stored = std::min((int) -list[0], (int) NSTAT);
    list++;
  }
  for (int n = 0; n < NSTAT; n++) {
    const bool maximum = (n == LARGEST_CLUSTER || n == PENETRATION || n == SAFETY);
    const double value = n < stored ? list[n] : 0.0;
    stat[n] = (maximum || comm->me == 0) ? value : 0.0;
  }
  total_step = -1;
}

/* ---------------------------------------------------------------------- */

double FixNVESubcycle::memory_usage()
{
  double bytes = (double) (vel.capacity() + acc.capacity() + deviation.capacity() +
                           span_path.capacity() + travel.capacity() + search_travel.capacity() +
                           x0.capacity() + step_path.capacity()) * sizeof(double);
  bytes += clustering.memory_usage();
  bytes += (double) work.capacity() * sizeof(double);
  bytes += (double) (partners.count.capacity() + partners.index.capacity() +
                     wall_reachable.capacity()) * sizeof(int);
  bytes += (double) partners.tag.capacity() * sizeof(tagint);
  bytes += (double) in_cluster.capacity();
  return bytes;
}
