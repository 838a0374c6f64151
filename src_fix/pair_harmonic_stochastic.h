/* -*- c++ -*- ----------------------------------------------------------
   Pair style harmonic/stochastic: the stochastic soft-sphere collision model
   of Tsuzuki (arXiv 2409.00454), DEM harmonic repulsion without damping that
   acts only during encounters drawn to interact (probability CI^2 each).
   Documentation: doc/pair_harmonic_stochastic.md
------------------------------------------------------------------------- */

#ifdef PAIR_CLASS
// clang-format off
PairStyle(harmonic/stochastic,PairHarmonicStochastic);
// clang-format on
#else

#ifndef LMP_PAIR_HARMONIC_STOCHASTIC_H
#define LMP_PAIR_HARMONIC_STOCHASTIC_H

#include "pair.h"

#include "cell_list.h"
#include "partner_table.h"

#include <string>
#include <utility>
#include <vector>

namespace LAMMPS_NS {

struct Encounter;
class FixStochasticEncounters;

class PairHarmonicStochastic : public Pair {
 public:
  PairHarmonicStochastic(class LAMMPS *);
  ~PairHarmonicStochastic() override;

  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
  void *extract(const char *, int &) override;
  double memory_usage() override;

  // the decision of the encounter of atoms a and b begun at step `begin`:
  // true if both atoms' draws fall below CI (a pure function of SEED, the IDs,
  // the step). ordinal 0: the encounter that goes on at the step end (the one
  // this style sees begin); k >= 1: the k-th of the pair's encounters that
  // began and ended within the step (fix nve/subcycle finds them)
  bool draw_interaction(tagint a, tagint b, bigint begin, int ordinal = 0) const;

  // The encounter state lives per atom in the fix (it migrates with the atoms
  // and goes into restart files) and is changed there only when an encounter
  // begins or ends; while a neighbor list lasts it is mirrored per list entry,
  // so that a step costs no search. After a new list is built the mirror is
  // laid out again (unpack_state).
  void unpack_state();
  void invalidate_mapping() { state_mapped = 0; }

  // set by fix nve/subcycle, which resolves every contact inside the step
  // itself: compute() then keeps the encounters, counts, energy and virial
  // of the contacts at the step boundary, but adds no force
  int subcycled;
  // fix nve/subcycle draws the decision of a pair that may touch within a step
  // although it is outside the vicinity at the step start (draw_interaction at
  // the step end, where this style then sees the encounter begin). Its
  // contacts of such encounters still in progress at the step end
  // (smaller ID, larger ID): they begin interacting, not overlapped.
  std::vector<std::pair<tagint, tagint>> carried;
  // fix nve/subcycle's pairs (smaller ID, larger ID) inside the vicinity at
  // both ends of the step that left it and came back within the step: their
  // encounter ended and a new one began, which this style begins at the step
  // end (a new draw) instead of going on with the old one
  std::vector<std::pair<tagint, tagint>> renewed;
  // fix nve/subcycle's table of interacting partners, filled for the local
  // atoms at every pass of compute_cells (null: none wanted)
  PartnerTable *partners = nullptr;
  // for fix nve/subcycle's count of the encounters within a step (set by it:
  // 0 none): the pass also lists the pairs just outside the vicinity, closer
  // than shell_span (the pairs of a local atom), and keeps its cell list,
  // both over the positions of the step end, which the fix's next step starts from
  double shell_span = 0.0;
  std::vector<std::pair<int, int>> shell;
  bigint shell_step = -1;    // the step of the pass that listed them
  int shell_nall = 0;        // the local and ghost atoms then
  const CellList &cell_list() const { return cells; }
  double vicinity_span() const { return cell_span; }
  FixStochasticEncounters *encounter_fix() const { return fix_encounters; }
  double vicinity_factor() const { return vicinity; }
  double stiffness(int itype, int jtype) const { return k[itype][jtype]; }

 protected:
  double ci;          // each atom's draw probability C_I
  int seed;           // positive integer seeding the draws
  double vicinity;    // an encounter lasts while r < vicinity * (r_i + r_j)
  double **k;         // spring constant per type pair (force/distance)
  double *maxrad;     // largest radius per atom type, sets the cutoff

  std::string fix_id;
  FixStochasticEncounters *fix_encounters;

  struct NeighborEncounter {
    bigint begin;    // step at which the encounter began
    int decision;    // EncounterDecision
    int active;      // 1 while the pair is inside the vicinity
  };
  std::vector<NeighborEncounter> neighbor_state;    // aligned with the neighbor list entries
  std::vector<int> neighbor_offset;                 // first entry of local atom i
  int state_mapped;                                 // 1 if neighbor_state matches the list
  bigint mapped_build;                              // neighbor->lastcall when it was mapped

  CellList cells;    // the pairs of a step under fix nve/subcycle (compute_cells)
  int stamp;         // the mark of the encounters the last pass saw (next_stamp)
  std::vector<int> seen_count;    // per local atom: its entries marked by this pass
  double cell_span;  // vicinity * 2 r_max, set by init_style

  void allocate();
  void ensure_encounter_fix();
  void compute_cells(int eflag);
  void next_stamp();
  void drop_unseen();
  // mark entry e of local atom i seen by this pass (once, however often it is
  // met); true the first time
  bool mark_seen(int i, Encounter *e, int mark);
  // an entry of local atom i added by this pass, already marked
  void count_seen(int i)
  {
    if (i < (int) seen_count.size()) seen_count[i]++;
  }
  bool in_vicinity(int i, int j, NeighborEncounter &e, double rsq, double radsum, double delx,
                   double dely, double delz, double *fi, int eflag);
  void end_encounter(int i, int j, NeighborEncounter &e);
  bool carried_contact(tagint a, tagint b) const;
  static void erase_encounter(std::vector<Encounter> &list, tagint partner);
};

}    // namespace LAMMPS_NS

#endif
#endif
