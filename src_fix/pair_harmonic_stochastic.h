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

#include <string>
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
  // true if both atoms' draws fall below CI (a pure function of SEED, the IDs, the step)
  bool draw_interaction(tagint a, tagint b, bigint begin) const;

 protected:
  double ci;          // each atom's draw probability C_I
  int seed;           // positive integer seeding the draws
  double vicinity;    // an encounter lasts while r < vicinity * (r_i + r_j)
  double **k;         // spring constant per type pair (force/distance)
  double *maxrad;     // largest radius per atom type, sets the cutoff

  std::string fix_id;
  FixStochasticEncounters *fix_encounters;
  std::vector<std::vector<Encounter>> fresh;    // this step's encounters, per local atom

  void allocate();
  void ensure_encounter_fix();
};

}    // namespace LAMMPS_NS

#endif
#endif
