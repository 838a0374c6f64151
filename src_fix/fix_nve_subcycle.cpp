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

  auto &clusters = clustering.clusters;
  int &nclusters = clustering.nclusters;
  const auto &missing = clustering.missing;
  nclusters = 0;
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
  bytes += clustering.memory_usage();
  bytes += (double) work.capacity() * sizeof(double);
  bytes += (double) (partners.count.capacity() + partners.index.capacity() +
                     wall_reachable.capacity()) * sizeof(int);
  bytes += (double) partners.tag.capacity() * sizeof(tagint);
  bytes += (double) in_cluster.capacity();
  return bytes;
}
