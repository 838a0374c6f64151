/* ----------------------------------------------------------------------
   Internal fix of pair style harmonic/stochastic: per-atom encounter state.
   See fix_stochastic_encounters.h and doc/pair_harmonic_stochastic.md.
------------------------------------------------------------------------- */

#include "fix_stochastic_encounters.h"

#include "pair_harmonic_stochastic.h"

#include "atom.h"
#include "comm.h"
#include "error.h"
#include "memory.h"

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

// exchange buffers are sized for at least this many partners per atom, so that
// an atom arriving mid-exchange with more partners than any local one still fits
static constexpr int MIN_PARTNER_CAPACITY = 32;
static constexpr int VALUES_PER_ENCOUNTER = 3;

/* ---------------------------------------------------------------------- */

FixStochasticEncounters::FixStochasticEncounters(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), pair(nullptr), contacts(nullptr), nmax_contacts(0), maxpartner(0),
    overlap_warned(0)
{
  if (narg != 3) error->all(FLERR, "Illegal fix STOCHASTIC_ENCOUNTERS command");

  restart_global = 1;
  restart_peratom = 1;
  create_attribute = 1;
  maxexchange_dynamic = 1;
  maxexchange = 1 + VALUES_PER_ENCOUNTER * MIN_PARTNER_CAPACITY;
  for (double &c : count) c = 0.0;

  peratom_flag = 1;
  size_peratom_cols = 0;
  peratom_freq = 1;
  // the same counts as compute pair harmonic/stochastic, but available on any
  // step (compute pair needs energy tallied on the step it is invoked)
  vector_flag = 1;
  size_vector = NCOUNT;
  global_freq = 1;
  extvector = 1;

  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
  for (int i = 0; i < atom->nlocal; i++) {
    encounters[i].clear();
    contacts[i] = 0.0;
  }
}

/* ---------------------------------------------------------------------- */

FixStochasticEncounters::~FixStochasticEncounters()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(contacts);
}

/* ---------------------------------------------------------------------- */

int FixStochasticEncounters::setmask()
{
  return POST_NEIGHBOR | MIN_POST_NEIGHBOR | POST_RUN;
}

/* ----------------------------------------------------------------------
   a new neighbor list: the pair style must lay its per-entry mirror of the
   encounter state out again before its next force computation
------------------------------------------------------------------------- */

void FixStochasticEncounters::post_neighbor()
{
  if (pair) pair->invalidate_mapping();
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::setup_post_neighbor()
{
  if (pair) pair->invalidate_mapping();
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::min_post_neighbor()
{
  if (pair) pair->invalidate_mapping();
}

/* ----------------------------------------------------------------------
   warn once (rank 0) if any encounter began with the spheres overlapping:
   the contact was entered within one step, so dt is too large for the speeds
------------------------------------------------------------------------- */

void FixStochasticEncounters::post_run()
{
  double overlapped = 0.0;
  MPI_Allreduce(&count[OVERLAPPED], &overlapped, 1, MPI_DOUBLE, MPI_SUM, world);
  if (overlapped > 0.0 && !overlap_warned) {
    overlap_warned = 1;
    if (comm->me == 0)
      error->warning(FLERR,
                     "Pair harmonic/stochastic: {:.0f} encounter(s) drawn to interact began with "
                     "the spheres already overlapping (timestep too large for the speeds, or "
                     "atoms placed overlapping); they pass through without force",
                     overlapped);
  }
}

/* ---------------------------------------------------------------------- */

double FixStochasticEncounters::compute_vector(int n)
{
  double total = 0.0;
  MPI_Allreduce(&count[n], &total, 1, MPI_DOUBLE, MPI_SUM, world);
  return total;
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::note_partner_count(int n)
{
  if (n > maxpartner) {
    maxpartner = n;
    const int capacity = maxpartner > MIN_PARTNER_CAPACITY ? maxpartner : MIN_PARTNER_CAPACITY;
    maxexchange = 1 + VALUES_PER_ENCOUNTER * capacity;
  }
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::grow_arrays(int nmax)
{
  if ((int) encounters.size() < nmax) encounters.resize(nmax);
  if (nmax > nmax_contacts) {
    memory->grow(contacts, nmax, "stochastic/encounters:contacts");
    nmax_contacts = nmax;
  }
  vector_atom = contacts;
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::copy_arrays(int i, int j, int /*delflag*/)
{
  encounters[j] = encounters[i];
  contacts[j] = contacts[i];
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::set_arrays(int i)
{
  encounters[i].clear();
  contacts[i] = 0.0;
}

/* ---------------------------------------------------------------------- */

int FixStochasticEncounters::pack_exchange(int i, double *buf)
{
  int m = 0;
  buf[m++] = encounters[i].size();
  for (const auto &e : encounters[i]) {
    buf[m++] = ubuf(e.partner).d;
    buf[m++] = ubuf(e.begin).d;
    buf[m++] = e.decision;
  }
  return m;
}

/* ---------------------------------------------------------------------- */

int FixStochasticEncounters::unpack_exchange(int nlocal, double *buf)
{
  int m = 0;
  const int n = static_cast<int>(buf[m++]);
  auto &list = encounters[nlocal];
  list.resize(n);
  for (int k = 0; k < n; k++) {
    list[k].partner = (tagint) ubuf(buf[m++]).i;
    list[k].begin = (bigint) ubuf(buf[m++]).i;
    list[k].decision = static_cast<int>(buf[m++]);
    list[k].seen = 0;
  }
  note_partner_count(n);
  return m;
}

/* ---------------------------------------------------------------------- */

int FixStochasticEncounters::pack_restart(int i, double *buf)
{
  // buf[0] is this fix's record length, as every per-atom restart record has
  int m = 1;
  m += pack_exchange(i, &buf[m]);
  buf[0] = m;
  return m;
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int i = 0; i < nth; i++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  unpack_exchange(nlocal, &extra[nlocal][m]);
}

/* ---------------------------------------------------------------------- */

int FixStochasticEncounters::size_restart(int nlocal)
{
  return 2 + VALUES_PER_ENCOUNTER * (int) encounters[nlocal].size();
}

/* ---------------------------------------------------------------------- */

int FixStochasticEncounters::maxsize_restart()
{
  int nmax = 0;
  for (int i = 0; i < atom->nlocal; i++)
    if ((int) encounters[i].size() > nmax) nmax = encounters[i].size();
  int nmax_all = 0;
  MPI_Allreduce(&nmax, &nmax_all, 1, MPI_INT, MPI_MAX, world);
  return 2 + VALUES_PER_ENCOUNTER * nmax_all;
}

/* ----------------------------------------------------------------------
   global restart: the cumulative counts, summed over ranks (called on all ranks)
------------------------------------------------------------------------- */

void FixStochasticEncounters::write_restart(FILE *fp)
{
  double total[NCOUNT];
  MPI_Allreduce(count, total, NCOUNT, MPI_DOUBLE, MPI_SUM, world);
  if (comm->me == 0) {
    int size = NCOUNT * sizeof(double);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(total, sizeof(double), NCOUNT, fp);
  }
}

/* ---------------------------------------------------------------------- */

void FixStochasticEncounters::restart(char *buf)
{
  // the totals live on rank 0 only, so that the sum over ranks stays right
  auto *total = (double *) buf;
  for (int k = 0; k < NCOUNT; k++) count[k] = (comm->me == 0) ? total[k] : 0.0;
}

/* ---------------------------------------------------------------------- */

double FixStochasticEncounters::memory_usage()
{
  double bytes = (double) encounters.capacity() * sizeof(std::vector<Encounter>);
  bytes += (double) nmax_contacts * sizeof(double);
  for (const auto &list : encounters) bytes += (double) list.capacity() * sizeof(Encounter);
  return bytes;
}
