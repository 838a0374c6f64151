/* ----------------------------------------------------------------------
   Pair style harmonic/stochastic. See pair_harmonic_stochastic.h and
   doc/pair_harmonic_stochastic.md.
------------------------------------------------------------------------- */

#include "pair_harmonic_stochastic.h"

#include "fix_stochastic_encounters.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"
#include "update.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

using namespace LAMMPS_NS;

namespace {

struct dbl3_t {
  double x, y, z;
};

// SplitMix64 finaliser (Steele, Lea, Flood 2014): a bijective 64-bit mixer
inline uint64_t mix64(uint64_t x)
{
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

// uniform in [0, 1) from the top 53 bits
inline double unit_double(uint64_t x)
{
  return (double) (x >> 11) * (1.0 / 9007199254740992.0);
}

Encounter *find_encounter(std::vector<Encounter> &list, tagint partner)
{
  for (auto &e : list)
    if (e.partner == partner) return &e;
  return nullptr;
}

}    // namespace

/* ---------------------------------------------------------------------- */

PairHarmonicStochastic::PairHarmonicStochastic(LAMMPS *lmp) :
    Pair(lmp), subcycled(0), ci(0.0), seed(0), vicinity(2.0), k(nullptr), maxrad(nullptr),
    fix_id(), fix_encounters(nullptr), state_mapped(0), mapped_build(-1), stamp(0),
    cell_span(0.0)
{
  single_enable = 0;
  restartinfo = 1;
  finitecutflag = 1;
  // pairs with a ghost atom are computed on both owning ranks (half list,
  // newton off) so each rank updates the encounter state of its own atoms;
  // the virial therefore cannot come from fdotr over owned + ghost atoms
  no_virial_fdotr_compute = 1;

  nextra = FixStochasticEncounters::NCOUNT;
  pvector = new double[nextra];
  for (int n = 0; n < nextra; n++) pvector[n] = 0.0;
}

/* ---------------------------------------------------------------------- */

PairHarmonicStochastic::~PairHarmonicStochastic()
{
  delete[] pvector;
  if (!fix_id.empty() && modify->nfix && modify->get_fix_by_id(fix_id)) modify->delete_fix(fix_id);

  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(k);
    memory->destroy(maxrad);
  }
}

/* ---------------------------------------------------------------------- */

bool PairHarmonicStochastic::draw_interaction(tagint a, tagint b, bigint begin,
                                              int ordinal) const
{
  const uint64_t lo = (uint64_t) (a < b ? a : b);
  const uint64_t hi = (uint64_t) (a < b ? b : a);
  uint64_t h = mix64((uint64_t) seed);
  h = mix64(h ^ lo);
  h = mix64(h ^ hi);
  h = mix64(h ^ (uint64_t) begin);
  // an encounter begun and ended within the step: its own dice
  if (ordinal > 0) h = mix64(h ^ (0x8000000000000000ULL | (uint64_t) ordinal));
  // one die per particle of the pair (paper, "Numerical analysis")
  const double u_first = unit_double(mix64(h ^ 1ULL));
  const double u_second = unit_double(mix64(h ^ 2ULL));
  return (u_first < ci) && (u_second < ci);
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);

  if (subcycled) {
    compute_cells(eflag);
    for (int n = 0; n < nextra; n++) pvector[n] = fix_encounters->count[n];
    return;
  }
  if (!state_mapped || mapped_build != neighbor->lastcall) unpack_state();
  for (int n = 0; n < nextra; n++) pvector[n] = fix_encounters->count[n];
  // a rank may own no atoms (then atom->x may not be allocated yet)
  if (list->inum == 0 || atom->nmax == 0) return;

  // contiguous view of x, as LAMMPS's OPT styles use
  const auto *_noalias const x = (dbl3_t *) atom->x[0];
  auto *_noalias const f = (dbl3_t *) atom->f[0];
  const double *_noalias const radius = atom->radius;
  const double vicinity_factor = vicinity;
  const int nlocal = atom->nlocal;
  if (nlocal > 0) memset(fix_encounters->contacts, 0, sizeof(double) * nlocal);

  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  NeighborEncounter *_noalias const states = neighbor_state.data();
  const int *_noalias const offset = neighbor_offset.data();

  // the hot loop only finds the pairs inside the vicinity; encounters and
  // contacts are rare in a rarefied gas and handled out of line
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double xtmp = x[i].x;
    const double ytmp = x[i].y;
    const double ztmp = x[i].z;
    const double radi = radius[i];
    const int *jlist = firstneigh[i];
    const int jnum = numneigh[i];
    NeighborEncounter *state = states + offset[i];
    double fi[3] = {0.0, 0.0, 0.0};
    bool touched = false;

    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double delx = xtmp - x[j].x;
      const double dely = ytmp - x[j].y;
      const double delz = ztmp - x[j].z;
      const double rsq = delx * delx + dely * dely + delz * delz;
      const double radsum = radi + radius[j];
      const double reach = vicinity_factor * radsum;
      // outside the vicinity: no encounter (one that was going on has ended)
      if (rsq >= reach * reach) {
        if (state[jj].active) end_encounter(i, j, state[jj]);
        continue;
      }
      touched |= in_vicinity(i, j, state[jj], rsq, radsum, delx, dely, delz, fi, eflag);
    }
    if (touched) {
      f[i].x += fi[0];
      f[i].y += fi[1];
      f[i].z += fi[2];
    }
  }
  for (int n = 0; n < nextra; n++) pvector[n] = fix_encounters->count[n];
}

/* ----------------------------------------------------------------------
   under fix nve/subcycle: the pairs inside the vicinity from a cell list of
   the current positions, built each step (a step moves the fastest atoms by
   a good part of the vicinity, so a neighbor list with a skin would be
   rebuilt every few steps, and its pairs out to the skin walked every step).
   Each pair of a local atom with a later local atom or with a ghost is seen
   once, as in the half list of the Verlet path; its encounter, if any, is
   looked up in the atom's list. An encounter whose pair is not inside the
   vicinity at this step has ended.
------------------------------------------------------------------------- */

void PairHarmonicStochastic::compute_cells(int eflag)
{
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  auto &lists = fix_encounters->encounters;
  if (nlocal > 0) memset(fix_encounters->contacts, 0, sizeof(double) * nlocal);
  // the encounters fix nve/subcycle found ended and begun anew within the
  // step: the old one is forgotten, so that the pass below begins the new one
  for (const auto &pr : renewed) {
    const int a = atom->map(pr.first), b = atom->map(pr.second);
    if (a >= 0 && a < nlocal) erase_encounter(lists[a], pr.second);
    if (b >= 0 && b < nlocal) erase_encounter(lists[b], pr.first);
  }
  renewed.clear();
  next_stamp();

  shell.clear();
  PartnerTable *table = partners;
  if (table) {
    table->reserve_atoms(std::max(nlocal, 1));
    std::fill(table->count.begin(), table->count.begin() + nlocal, 0);
  }
  if (nlocal > 0) {
    double **x = atom->x;
    const double *radius = atom->radius;
    const tagint *tag = atom->tag;
    const double span = std::max(cell_span, shell_span);
    cells.build(x, nall, domain->dimension, span);
    double fi[3] = {0.0, 0.0, 0.0};    // no force under nve/subcycle
    const int mark = stamp;
    const bool listing = shell_span > 0.0;
    cells.pairs(span, [&](int i, int j, double rsq) {
      if (i >= nlocal) return;    // two ghosts
      const double radsum = radius[i] + radius[j];
      const double reach = vicinity * radsum;
      if (rsq >= reach * reach) {
        if (listing) shell.emplace_back(i, j);
        return;
      }
      Encounter *known = find_encounter(lists[i], tag[j]);
      if (known) {
        if (mark_seen(i, known, mark)) {
          const bool interacting = known->decision == ENCOUNTER_INTERACT;
          if (table && interacting) table->add(i, tag[j], j);
          if (j < nlocal) {
            // j's entry for i (the same decision) is not looked up: it counts
            // as seen, and drop_unseen reads its mark from this one if it must
            seen_count[j]++;
            if (table && interacting) table->add(j, tag[i], i);
          }
        }
        // an encounter going on: only a contact has more to do
        if (known->decision != ENCOUNTER_INTERACT || rsq >= radsum * radsum) return;
      }
      NeighborEncounter e{-1, ENCOUNTER_PASS, 0};
      if (known) e = {known->begin, known->decision, 1};
      const double delx = x[i][0] - x[j][0];
      const double dely = x[i][1] - x[j][1];
      const double delz = x[i][2] - x[j][2];
      in_vicinity(i, j, e, rsq, radsum, delx, dely, delz, fi, eflag);
    });
  }

  shell_step = update->ntimestep;
  shell_nall = nall;

  // the encounters not seen inside the vicinity have ended
  drop_unseen();
  if (table) {
    table->step = update->ntimestep;
    table->nlocal = nlocal;
  }
}

/* ----------------------------------------------------------------------
   a pass that looks at every ongoing encounter (compute_cells,
   unpack_state) marks those it sees with a new stamp (1, 2, ...; 0 is an
   entry not seen yet) and then drops the others
------------------------------------------------------------------------- */

void PairHarmonicStochastic::next_stamp()
{
  stamp = stamp < 1 || stamp == INT32_MAX ? 1 : stamp + 1;
  // how many of each atom's encounters the pass marks (mark_seen, and the new
  // ones in_vicinity adds), so that drop_unseen looks only into lists with an
  // unmarked entry
  seen_count.assign(std::max(atom->nlocal, 1), 0);
}

bool PairHarmonicStochastic::mark_seen(int i, Encounter *e, int mark)
{
  if (e->seen == mark) return false;
  e->seen = mark;
  seen_count[i]++;
  return true;
}

void PairHarmonicStochastic::drop_unseen()
{
  auto &lists = fix_encounters->encounters;
  const int *counted = seen_count.data();
  const int nlocal = atom->nlocal;
  const tagint *tag = atom->tag;
  for (int i = 0; i < nlocal; i++) {
    auto &list_i = lists[i];
    const std::size_t n = list_i.size();
    if ((std::size_t) counted[i] == n) continue;
    std::size_t kept = 0;
    for (std::size_t k = 0; k < n; k++) {
      bool seen = list_i[k].seen == stamp;
      if (!seen) {
        // the entry of a pair with a local atom of smaller index p is marked
        // on p's side only (compute_cells); p's list is compacted already, and
        // keeps that entry if it was seen
        const int p = atom->map(list_i[k].partner);
        if (p >= 0 && p < i) {
          const Encounter *mirror = find_encounter(lists[p], tag[i]);
          seen = mirror && mirror->seen == stamp;
        }
      }
      if (seen) list_i[kept++] = list_i[k];
    }
    if (kept != n) list_i.resize(kept);
  }
}

/* ----------------------------------------------------------------------
   a pair inside the vicinity: begin its encounter if it has none (roll the
   dice), then apply the contact force if it interacts and overlaps; returns
   true if a force acted on i (accumulated in fi)
------------------------------------------------------------------------- */

bool PairHarmonicStochastic::in_vicinity(int i, int j, NeighborEncounter &e, double rsq,
                                         double radsum, double delx, double dely, double delz,
                                         double *fi, int eflag)
{
  const int nlocal = atom->nlocal;
  if (!e.active) {
    // an encounter begins: both atoms roll their dice once for all of it
    const tagint tagi = atom->tag[i];
    const tagint tagj = atom->tag[j];
    const bigint step = update->ntimestep;
    e.active = 1;
    e.begin = step;
    if (!draw_interaction(tagi, tagj, step))
      e.decision = ENCOUNTER_PASS;
    else if (rsq < radsum * radsum && !carried_contact(tagi, tagj))
      e.decision = ENCOUNTER_OVERLAPPED;
    else
      e.decision = ENCOUNTER_INTERACT;
    // the per-atom lists, which travel with the atoms, change only here and in
    // end_encounter(): events, not steps
    auto &lists = fix_encounters->encounters;
    lists[i].push_back({tagj, step, e.decision, stamp});
    fix_encounters->note_partner_count(lists[i].size());
    count_seen(i);
    // compute_cells' table of interacting partners (under fix nve/subcycle)
    PartnerTable *table = subcycled ? partners : nullptr;
    if (table && e.decision == ENCOUNTER_INTERACT) table->add(i, tagj, j);
    if (j < nlocal) {
      lists[j].push_back({tagi, step, e.decision, stamp});
      fix_encounters->note_partner_count(lists[j].size());
      count_seen(j);
      if (table && e.decision == ENCOUNTER_INTERACT) table->add(j, tagi, i);
    }
    // a pair with a ghost atom is seen on two ranks: count it where the
    // smaller ID is owned
    if (j < nlocal || tagi < tagj) {
      double *count = fix_encounters->count;
      count[FixStochasticEncounters::BEGUN] += 1.0;
      if (e.decision != ENCOUNTER_PASS) count[FixStochasticEncounters::INTERACTING] += 1.0;
      if (e.decision == ENCOUNTER_OVERLAPPED) count[FixStochasticEncounters::OVERLAPPED] += 1.0;
    }
  }

  // contact force (paper, eq. springfrommd): k (r_i + r_j - r) along n_ij
  if (e.decision != ENCOUNTER_INTERACT || rsq >= radsum * radsum || rsq == 0.0) return false;
  const double r = sqrt(rsq);
  const double kij = k[atom->type[i]][atom->type[j]];
  const double fpair = kij * (radsum - r) / r;

  double *contacts = fix_encounters->contacts;
  contacts[i] += 1.0;
  if (j < nlocal) contacts[j] += 1.0;
  if (!subcycled) {
    fi[0] += delx * fpair;
    fi[1] += dely * fpair;
    fi[2] += delz * fpair;
    if (j < nlocal) {
      double **f = atom->f;
      f[j][0] -= delx * fpair;
      f[j][1] -= dely * fpair;
      f[j][2] -= delz * fpair;
    }
  }

  if (evflag) {
    const double evdwl = eflag ? 0.5 * kij * (radsum - r) * (radsum - r) : 0.0;
    ev_tally(i, j, nlocal, 0, evdwl, 0.0, fpair, delx, dely, delz);
  }
  return !subcycled;
}

/* ---------------------------------------------------------------------- */

bool PairHarmonicStochastic::carried_contact(tagint a, tagint b) const
{
  const std::pair<tagint, tagint> key = a < b ? std::make_pair(a, b) : std::make_pair(b, a);
  for (const auto &c : carried)
    if (c == key) return true;
  return false;
}

/* ----------------------------------------------------------------------
   the pair has left the vicinity: its encounter ends, on both atoms' lists
------------------------------------------------------------------------- */

void PairHarmonicStochastic::end_encounter(int i, int j, NeighborEncounter &e)
{
  e.active = 0;
  auto &lists = fix_encounters->encounters;
  const tagint *tag = atom->tag;
  erase_encounter(lists[i], tag[j]);
  if (j < atom->nlocal) erase_encounter(lists[j], tag[i]);
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::erase_encounter(std::vector<Encounter> &list, tagint partner)
{
  for (std::size_t k = 0; k < list.size(); k++) {
    if (list[k].partner == partner) {
      list[k] = list.back();
      list.pop_back();
      return;
    }
  }
}

/* ----------------------------------------------------------------------
   lay the per-atom encounter lists onto a new neighbor list; an encounter
   whose pair is not in the new list has ended (the pair is beyond the cutoff)
------------------------------------------------------------------------- */

void PairHarmonicStochastic::unpack_state()
{
  auto &lists = fix_encounters->encounters;
  const tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;

  int nall = 0;
  if ((int) neighbor_offset.size() < atom->nmax) neighbor_offset.resize(atom->nmax);
  for (int ii = 0; ii < inum; ii++) {
    neighbor_offset[ilist[ii]] = nall;
    nall += numneigh[ilist[ii]];
  }
  neighbor_state.resize(nall > 0 ? nall : 1);

  next_stamp();
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const int *jlist = firstneigh[i];
    NeighborEncounter *state = &neighbor_state[neighbor_offset[i]];
    for (int jj = 0; jj < numneigh[i]; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      Encounter *known = find_encounter(lists[i], tag[j]);
      if (known) {
        mark_seen(i, known, stamp);
        if (j < nlocal) {
          Encounter *other = find_encounter(lists[j], tag[i]);
          if (other) mark_seen(j, other, stamp);
        }
        state[jj].active = 1;
        state[jj].begin = known->begin;
        state[jj].decision = known->decision;
      } else {
        state[jj].active = 0;
        state[jj].begin = -1;
        state[jj].decision = ENCOUNTER_PASS;
      }
    }
  }

  drop_unseen();

  state_mapped = 1;
  mapped_build = neighbor->lastcall;
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::allocate()
{
  allocated = 1;
  const int np1 = atom->ntypes + 1;

  memory->create(setflag, np1, np1, "pair:setflag");
  for (int i = 1; i < np1; i++)
    for (int j = i; j < np1; j++) setflag[i][j] = 0;

  memory->create(cutsq, np1, np1, "pair:cutsq");
  memory->create(k, np1, np1, "pair:k");
  memory->create(maxrad, np1, "pair:maxrad");
  for (int i = 0; i < np1; i++) maxrad[i] = 0.0;
}

/* ----------------------------------------------------------------------
   pair_style harmonic/stochastic CI SEED [vicinity F]
------------------------------------------------------------------------- */

void PairHarmonicStochastic::settings(int narg, char **arg)
{
  if (narg < 2)
    error->all(FLERR,
               "Pair style harmonic/stochastic requires CI and SEED: "
               "pair_style harmonic/stochastic CI SEED [vicinity F]");

  ci = utils::numeric(FLERR, arg[0], false, lmp);
  if (ci < 0.0 || ci > 1.0)
    error->all(FLERR, "Pair style harmonic/stochastic CI must be in [0, 1], got {}", arg[0]);

  const bigint seed_value = utils::bnumeric(FLERR, arg[1], false, lmp);
  if (seed_value <= 0 || seed_value > MAXSMALLINT)
    error->all(FLERR,
               "Pair style harmonic/stochastic SEED must be a positive integer below 2^31, got {}",
               arg[1]);
  seed = (int) seed_value;

  vicinity = 2.0;
  int iarg = 2;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "vicinity") == 0) {
      if (iarg + 2 > narg)
        error->all(FLERR, "Pair style harmonic/stochastic keyword vicinity needs a value F > 1");
      vicinity = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (vicinity <= 1.0)
        error->all(FLERR,
                   "Pair style harmonic/stochastic vicinity F must be > 1 (an encounter must begin "
                   "before contact), got {}",
                   arg[iarg + 1]);
      iarg += 2;
    } else {
      error->all(FLERR, "Unknown pair_style harmonic/stochastic keyword: {} (allowed: vicinity)",
                 arg[iarg]);
    }
  }
}

/* ----------------------------------------------------------------------
   pair_coeff I J K
------------------------------------------------------------------------- */

void PairHarmonicStochastic::coeff(int narg, char **arg)
{
  if (narg != 3)
    error->all(FLERR, "Pair coeff for harmonic/stochastic needs exactly: pair_coeff I J K");
  if (!allocated) allocate();

  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);

  const double k_one = utils::numeric(FLERR, arg[2], false, lmp);
  if (k_one <= 0.0)
    error->all(FLERR, "Pair coeff K for harmonic/stochastic must be > 0 (force/distance), got {}",
               arg[2]);

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    for (int j = (jlo > i ? jlo : i); j <= jhi; j++) {
      k[i][j] = k_one;
      setflag[i][j] = 1;
      count++;
    }
  }
  if (count == 0) error->all(FLERR, "Incorrect args for pair coefficients");

  // created here, not only in init_style, so that dump custom and compute
  // commands can refer to f_HARMONIC_STOCHASTIC_ENCOUNTERS before the first run
  ensure_encounter_fix();
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::init_style()
{
  if (!atom->radius_flag || !atom->rmass_flag)
    error->all(FLERR,
               "Pair style harmonic/stochastic requires atom attributes radius and rmass "
               "(atom_style sphere)");
  if (!atom->tag_enable)
    error->all(FLERR, "Pair style harmonic/stochastic requires atom IDs (atom_modify id yes)");

  // fix nve/subcycle resolves the contacts inside the step: no force here, and
  // the pairs come from a cell list of each step (compute_cells), not from a
  // neighbor list
  subcycled = modify->get_fix_by_style("^nve/subcycle$").empty() ? 0 : 1;
  // fix nve/subcycle hands its table of partners over in its init(), after this
  partners = nullptr;
  shell_span = 0.0;
  shell_step = -1;
  if (!subcycled) neighbor->add_request(this, NeighConst::REQ_NEWTON_OFF);
  carried.clear();
  renewed.clear();

  ensure_encounter_fix();

  // the cutoff covers the vicinity of the largest spheres of each type
  const int ntypes = atom->ntypes;
  std::vector<double> local(ntypes + 1, 0.0), global(ntypes + 1, 0.0);
  for (int i = 0; i < atom->nlocal; i++)
    if (atom->radius[i] > local[atom->type[i]]) local[atom->type[i]] = atom->radius[i];
  MPI_Allreduce(local.data(), global.data(), ntypes + 1, MPI_DOUBLE, MPI_MAX, world);
  for (int t = 1; t <= ntypes; t++) maxrad[t] = global[t];
  // the widest vicinity of any pair: the cells of compute_cells
  double rmax = 0.0;
  for (int t = 1; t <= ntypes; t++) rmax = std::max(rmax, maxrad[t]);
  cell_span = vicinity * 2.0 * rmax;
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::ensure_encounter_fix()
{
  // the first instance of the style keeps its state in HARMONIC_STOCHASTIC_ENCOUNTERS, a
  // second one (pair hybrid) in HARMONIC_STOCHASTIC_ENCOUNTERS_2, ...: an ID per
  // instance, as LAMMPS names its NEIGH_HISTORY fixes, so that two never share state
  if (fix_encounters && modify->get_fix_by_id(fix_id) != (Fix *) fix_encounters)
    fix_encounters = nullptr;    // deleted by unfix: make a new one
  if (!fix_encounters) {
    const std::string base = "HARMONIC_STOCHASTIC_ENCOUNTERS";
    for (int n = 1;; n++) {
      const std::string id = (n == 1) ? base : base + "_" + std::to_string(n);
      auto *found = modify->get_fix_by_id(id);
      if (!found) {
        fix_id = id;
        fix_encounters =
            dynamic_cast<FixStochasticEncounters *>(modify->add_fix(id + " all STOCHASTIC_ENCOUNTERS"));
        break;
      }
      auto *mine = dynamic_cast<FixStochasticEncounters *>(found);
      if (mine && (mine->pair == nullptr || mine->pair == this)) {
        fix_id = id;
        fix_encounters = mine;
        break;
      }
    }
  }
  if (!fix_encounters)
    error->all(FLERR, "Pair style harmonic/stochastic could not create its encounter fix");
  fix_encounters->pair = this;
}

/* ---------------------------------------------------------------------- */

double PairHarmonicStochastic::init_one(int i, int j)
{
  // unset cross terms: the mixing rule of LAMMPS for an energy (geometric)
  if (setflag[i][j] == 0) k[i][j] = mix_energy(k[i][i], k[j][j], 1.0, 1.0);
  k[j][i] = k[i][j];
  return vicinity * (maxrad[i] + maxrad[j]);
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::write_restart(FILE *fp)
{
  write_restart_settings(fp);
  for (int i = 1; i <= atom->ntypes; i++) {
    for (int j = i; j <= atom->ntypes; j++) {
      fwrite(&setflag[i][j], sizeof(int), 1, fp);
      if (setflag[i][j]) fwrite(&k[i][j], sizeof(double), 1, fp);
    }
  }
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::read_restart(FILE *fp)
{
  read_restart_settings(fp);
  allocate();
  const int me = comm->me;
  for (int i = 1; i <= atom->ntypes; i++) {
    for (int j = i; j <= atom->ntypes; j++) {
      if (me == 0) utils::sfread(FLERR, &setflag[i][j], sizeof(int), 1, fp, nullptr, error);
      MPI_Bcast(&setflag[i][j], 1, MPI_INT, 0, world);
      if (setflag[i][j]) {
        if (me == 0) utils::sfread(FLERR, &k[i][j], sizeof(double), 1, fp, nullptr, error);
        MPI_Bcast(&k[i][j], 1, MPI_DOUBLE, 0, world);
      }
    }
  }
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::write_restart_settings(FILE *fp)
{
  fwrite(&ci, sizeof(double), 1, fp);
  fwrite(&seed, sizeof(int), 1, fp);
  fwrite(&vicinity, sizeof(double), 1, fp);
}

/* ---------------------------------------------------------------------- */

void PairHarmonicStochastic::read_restart_settings(FILE *fp)
{
  if (comm->me == 0) {
    utils::sfread(FLERR, &ci, sizeof(double), 1, fp, nullptr, error);
    utils::sfread(FLERR, &seed, sizeof(int), 1, fp, nullptr, error);
    utils::sfread(FLERR, &vicinity, sizeof(double), 1, fp, nullptr, error);
  }
  MPI_Bcast(&ci, 1, MPI_DOUBLE, 0, world);
  MPI_Bcast(&seed, 1, MPI_INT, 0, world);
  MPI_Bcast(&vicinity, 1, MPI_DOUBLE, 0, world);
}

/* ---------------------------------------------------------------------- */

void *PairHarmonicStochastic::extract(const char *str, int &dim)
{
  dim = 0;
  if (strcmp(str, "ci") == 0) return (void *) &ci;
  if (strcmp(str, "vicinity") == 0) return (void *) &vicinity;
  dim = 2;
  if (strcmp(str, "k") == 0) return (void *) k;
  return nullptr;
}

/* ---------------------------------------------------------------------- */

double PairHarmonicStochastic::memory_usage()
{
  double bytes = Pair::memory_usage();
  bytes += (double) neighbor_state.capacity() * sizeof(NeighborEncounter);
  bytes += (double) neighbor_offset.capacity() * sizeof(int);
  bytes += cells.memory_usage();
  return bytes;
}
