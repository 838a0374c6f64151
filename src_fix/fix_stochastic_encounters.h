/* -*- c++ -*- ----------------------------------------------------------
   Internal fix of pair style harmonic/stochastic: per-atom encounter state.

   An encounter of atoms i and j lasts while their centre distance stays below
   the vicinity F (r_i + r_j). Its decision (interact or pass through) is drawn
   once, when it begins, and must be remembered until it ends. That memory is
   per pair, so it is stored per atom (each atom lists its current partners)
   and migrates with the atoms, is copied when atoms are sorted, and is written
   to restart files. This plays the role that fix NEIGH_HISTORY plays for the
   granular pair styles; the LAMMPS wheel lacks fix_neigh_history.h.
------------------------------------------------------------------------- */

#ifdef FIX_CLASS
// clang-format off
FixStyle(STOCHASTIC_ENCOUNTERS,FixStochasticEncounters);
// clang-format on
#else

#ifndef LMP_FIX_STOCHASTIC_ENCOUNTERS_H
#define LMP_FIX_STOCHASTIC_ENCOUNTERS_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

// Decision of one encounter. OVERLAPPED: drawn to interact, but the spheres
// already overlapped when the encounter began; it passes through without force.
enum EncounterDecision { ENCOUNTER_PASS = 0, ENCOUNTER_INTERACT = 1, ENCOUNTER_OVERLAPPED = 2 };

struct Encounter {
  tagint partner;    // atom ID of the other atom of the pair
  bigint begin;      // timestep at which the encounter began
  int decision;      // EncounterDecision
  int seen;          // scratch of PairHarmonicStochastic (unpack_state, compute_cells), not stored
};

class FixStochasticEncounters : public Fix {
 public:
  FixStochasticEncounters(class LAMMPS *, int, char **);
  ~FixStochasticEncounters() override;
  int setmask() override;
  void setup_post_neighbor() override;
  void post_neighbor() override;
  void min_post_neighbor() override;
  void post_run() override;
  double compute_vector(int) override;

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  double memory_usage() override;

  // record that some atom now has n current partners (sizes exchange buffers)
  void note_partner_count(int n);

  // the pair style that keeps the live state per neighbor entry (may be null)
  class PairHarmonicStochastic *pair;

  // current encounters of each local atom, indexed like atom->x
  std::vector<std::vector<Encounter>> encounters;

  // per-atom output: number of spheres this atom is in contact with and
  // interacting with (force on), set by the pair style every step
  double *contacts;

  // cumulative counts on this rank: encounters begun, drawn to interact,
  // drawn to interact but begun overlapped; summed over ranks on output
  enum { BEGUN = 0, INTERACTING = 1, OVERLAPPED = 2, NCOUNT = 3 };
  double count[NCOUNT];

 private:
  int nmax_contacts;
  int maxpartner;    // high-water mark of partners per atom on this rank
  int overlap_warned;
};

}    // namespace LAMMPS_NS

#endif
#endif
