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
------------------------------------------------------------------------- */

#include "fix_nve_subcycle.h"

#include "cluster_integrator.h"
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
// the search ahead tries every seeker against every reacher up to this many
// pairs (a few microseconds); beyond, it builds a cell list
static constexpr std::size_t BRUTE_FORCE_PAIRS = 1024;
// count_passes: the pair style lists the pairs closer than SHELL times the
// vicinity; the faster atoms look for theirs beyond
static constexpr double SHELL = 1.0625;

using namespace contact_math;

/* ----------------------------------------------------------------------
   fix ID group nve/subcycle [substeps N] [binary exact|rk4]
------------------------------------------------------------------------- */

FixNVESubcycle::FixNVESubcycle(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), substeps(200), binary_exact(1), pair(nullptr), walls(nullptr), vicinity(2.0),
    min_radius(0.0), max_radius(0.0), total_step(-1), cells_built(0),
    comm_mode(COMM_STEP), nclusters(0)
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

/* ---------------------------------------------------------------------- */

int FixNVESubcycle::find(int i)
{
  while (parent[i] != i) {
    parent[i] = parent[parent[i]];
    i = parent[i];
  }
  return i;
}

void FixNVESubcycle::unite(int i, int j)
{
  i = find(i);
  j = find(j);
  if (i == j) return;
  // the root is the atom of smaller ID, whatever the rank
  if (atom->tag[j] < atom->tag[i]) std::swap(i, j);
  parent[j] = i;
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

/* ----------------------------------------------------------------------
   smallest distance of atoms i and j over [0, T] in free flight (the
   relative motion is a line; a relative acceleration is bounded away)
------------------------------------------------------------------------- */

double FixNVESubcycle::min_free_distance(int i, int j, double T) const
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

bool FixNVESubcycle::may_touch(int i, int j, double R, double distsq, double T,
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
  double **x = atom->x;
  double *radius = atom->radius;
  int *mask = atom->mask;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int ndim = domain->dimension;
  const int wallbit = walls ? walls->groupbit : 0;

  // span_path, travel and deviation of each atom over the span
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

  nclusters = 0;
  if (pair) build_clusters(h);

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
  if (pair && depth < MAX_SPLIT) {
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
      // (travel_max: the largest travel of all atoms, from build_clusters)
      const double range =
          std::max(vicinity * 2.0 * max_radius, 2.0 * max_radius + tc + travel_max);
      local[1] = std::max(local[1], sqrt(dot3(diag, diag)) + range);
    }
    double all[2] = {local[0], local[1]};
    if (comm->nprocs > 1) MPI_Allreduce(local, all, 2, MPI_DOUBLE, MPI_MAX, world);
    double ghost = comm->cutghost[0];
    for (int d = 1; d < ndim; d++) ghost = std::min(ghost, comm->cutghost[d]);
    if (all[0] > SPLIT_SIZE || all[1] > ghost) {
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
      return;
    }
  }
  if (pair) pair->carried.clear();

  // integrate the clusters this rank owns a member of, then the free atoms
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
  for (int i = 0; i < nlocal; i++) step_path[i] += span_path[i];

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

void FixNVESubcycle::build_clusters(double dt)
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
    close_clusters(dt);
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

void FixNVESubcycle::draw_ahead(const std::vector<int> *from)
{
  double **x = atom->x;
  double *radius = atom->radius;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int ndim = domain->dimension;
  const bigint step = update->ntimestep;
  if (nall < 2) return;

  double amax = 0.0;
  for (int i = 0; i < nall; i++) amax = std::max(amax, search_travel[i]);
  const double *_noalias const searched = search_travel.data();
  // s_i: the distance atom i has moved since the step start (0 in a span
  // that begins there)
  auto moved_by = [&](int i) {
    if (!moved) return 0.0;
    const double *p = &x0[3 * (std::size_t) i];
    const double del[3] = {x[i][0] - p[0], x[i][1] - p[1], x[i][2] - p[2]};
    return sqrt(dot3(del, del));
  };

  auto build_cells = [&]() {
    cells_built = 1;
    cells.build(x, nall, ndim, vicinity * 2.0 * max_radius);
  };
  // a pair outside the vicinity within the bound (and, searching again, not
  // within the bound before), drawn to interact
  auto candidate = [&](int i, int j) {
    // within the bound now, outside the vicinity at the step start
    const double delx = x[i][0] - x[j][0];
    const double dely = x[i][1] - x[j][1];
    const double delz = x[i][2] - x[j][2];
    const double rsq = delx * delx + dely * dely + delz * delz;
    const double radsum = radius[i] + radius[j];
    const double lim = radsum + searched[i] + searched[j];
    if (rsq >= lim * lim) return;
    const double vdist = vicinity * radsum;
    if (start_distsq(i, j) < vdist * vdist) return;
    if (from) {
      const double before = radsum + search_travel_before[i] + search_travel_before[j];
      if (rsq < before * before) return;    // found already
    }
    if (!pair->draw_interaction(tag[i], tag[j], step)) return;
    joinable.push_back({i, j, radsum, NAN, rsq});
    involved[i] = involved[j] = 1;
  };

  // a pair to draw has A + s of its two atoms above (F - 1)(r_i + r_j),
  // at least `full` (less a margin for round-off)
  const double full = (vicinity - 1.0) * 2.0 * min_radius * (1.0 - 1e-6);

  // the pairs of the seekers: the other atom j of such a pair has A + s
  // above full less the seeker's, so only these "reachers" can be one. They
  // are few (the fast atoms and the raised cluster members): every seeker is
  // tried against every reacher, each pair once (from the seeker of the
  // smaller index if both seek); with many, through a cell list
  auto search_from_seekers = [&]() {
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
          candidate(i, j);
        }
      return;
    }
    if (!cells_built) build_cells();
    for (int i : seekers)
      cells.visit(i, 2.0 * max_radius + searched[i] + amax, [&](int j) {
        if (seeker[j] && j < i) return;
        candidate(i, j);
      });
  };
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
    search_from_seekers();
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
  search_from_seekers();
}

/* ----------------------------------------------------------------------
   the closure of build_clusters: join the candidate pairs that may touch,
   with each member's deviation and travel bounded from its cluster's
   energy, until no pair joins. A pair's test depends only on the bounds of
   its two atoms, so after the first pass only the pairs of atoms whose bounds
   grew (and candidates added since the last call) are tested again; and the
   bounds depend only on the clusters, so a pass that joins nothing ends it.
------------------------------------------------------------------------- */

void FixNVESubcycle::close_clusters(double dt)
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
  auto end_of = [&](const Knot *K, int m, int k) { return k == m ? T : K[k].t; };
  bool inside = s0;
  int entries = 0;
  auto state = [&](bool now) {
    if (now != inside) {
      if (now) entries++;
      inside = now;
    }
  };
  int ki = 0, kj = 0;
  double ta = 0.0;
  while (true) {
    const double ei = end_of(Ki, mi, ki), ej = end_of(Kj, mj, kj);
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
        if (!final) state(r0 < V);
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
      for (int c = 0; c < ncrit; c++) state(poly_eval(F, 6, crit[c]) < 0.0);
      if (!final) state(poly_eval(F, 6, H) < 0.0);
    }
    if (final) break;
    if (ei <= tb && ki < mi) ki++;
    if (ej <= tb && kj < mj) kj++;
    ta = tb;
  }
  state(s1);
  return entries;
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
  double **x = atom->x;
  double **v = atom->v;
  double *radius = atom->radius;
  tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const bigint step = update->ntimestep;

  // the end states: the atoms' own (LAMMPS keeps x and v contiguous), or with
  // ghosts a copy that their paths from their owners complete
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

  double *count = pair->encounter_fix()->count;
  auto found = [&](int a, int b, int completed, bool renew) {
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
  };
  auto end_distsq = [&](int a, int b) {
    const double delx = xend[3 * a] - xend[3 * b];
    const double dely = xend[3 * a + 1] - xend[3 * b + 1];
    const double delz = xend[3 * a + 2] - xend[3 * b + 2];
    return delx * delx + dely * dely + delz * delz;
  };
  // two simple atoms outside the vicinity at the start (squared distance rsq):
  // a straight line relative to each other
  auto simple_pair = [&](int a, int b, double rsq) {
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
    if (dot3(Q, Q) < V * V) found(a, b, 1, false);
  };
  for (const auto &pr : *shell)
    if (simple[pr.first] && simple[pr.second])
      simple_pair(pr.first, pr.second, start_distsq(pr.first, pr.second));
  // two simple atoms farther apart than shell_span: the fast one looks for
  // them (each pair once)
  const double shellsq = shell_span * shell_span;
  for (int a : fast) {
    const double search_a = sqrt(vmax * vmax + (step_path[a] + dmax) * (step_path[a] + dmax));
    grid->visit_within(a, search_a, [&](int b, double rsq) {
      if (rsq < shellsq) return;    // in the shell list
      if (!simple[b] || (a >= nlocal && b >= nlocal)) return;
      if (step_path[b] > beyond && b < a) return;
      simple_pair(a, b, rsq);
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
      found(i, j, completed, s0 && s1 && entries >= 1);
    });
  }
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
  bytes += cells.memory_usage();
  bytes += (double) work.capacity() * sizeof(double);
  bytes += (double) (partners.count.capacity() + partners.index.capacity() + parent.capacity() +
                     root_of.capacity() + slot.capacity() + involved_atoms.capacity() +
                     wall_reachable.capacity()) * sizeof(int);
  bytes += (double) partners.tag.capacity() * sizeof(tagint);
  bytes += (double) (missing.capacity() + involved.capacity() + in_cluster.capacity());
  bytes += (double) joinable.capacity() * sizeof(Candidate);
  for (const auto &c : clusters) bytes += (double) c.capacity() * sizeof(int);
  return bytes;
}
