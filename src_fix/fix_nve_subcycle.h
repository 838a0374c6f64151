/* -*- c++ -*- ----------------------------------------------------------
   Fix nve/subcycle: the integrator of the stochastic soft-sphere gas that
   resolves every contact inside a large step. Free flight under a constant
   force (uniform gravity) is a parabola and is taken in one step; walls of
   fix wall/impulse are hit at the exact crossing time; the pairs predicted
   to touch during the step (with everything they may touch) are integrated
   together by RK4 sub-steps with exact entry, exit and wall times.
   Documentation: doc/fix_nve_subcycle.md
------------------------------------------------------------------------- */

#ifdef FIX_CLASS
// clang-format off
FixStyle(nve/subcycle,FixNVESubcycle);
// clang-format on
#else

#ifndef LMP_FIX_NVE_SUBCYCLE_H
#define LMP_FIX_NVE_SUBCYCLE_H

#include "fix.h"

#include <string>
#include <vector>

namespace LAMMPS_NS {

class FixNVESubcycle : public Fix {
 public:
  FixNVESubcycle(class LAMMPS *, int, char **);
  ~FixNVESubcycle() override;
  int setmask() override;
  void init() override;
  void initial_integrate(int) override;
  double compute_vector(int) override;
  int pack_forward_comm(int, int *, double *, int, int *) override;
  void unpack_forward_comm(int, int, double *) override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  double memory_usage() override;

  // global vector: contacts resolved, RK4 sub-steps, clusters integrated,
  // largest cluster, wall hits resolved, contact time, largest penetration,
  // largest step-safety ratio
  enum {
    CONTACTS = 0,
    SUBSTEPS,
    CLUSTERS,
    LARGEST_CLUSTER,
    WALL_HITS,
    CONTACT_TIME,
    PENETRATION,
    SAFETY,
    NSTAT
  };

  struct Member;
  struct Link;

 protected:
  int substeps;    // RK4 sub-steps per contact time t_c = pi sqrt(mu / K)

  class PairHarmonicStochastic *pair;
  class FixWallImpulse *walls;
  double vicinity;     // encounter reach F of the pair style
  double min_radius;   // smallest radius of any atom (global)

  double stat[NSTAT];     // this rank's share (sums) or value (maxima)
  double total[NSTAT];    // summed / maximised over ranks
  bigint total_step;

  // per atom, local and ghost, for one step
  std::vector<double> vel, acc;    // velocity and constant acceleration f/m
  std::vector<std::vector<tagint>> partner_tags;    // interacting encounters
  std::vector<int> parent;                          // union-find of clusters
  std::vector<double> deviation;    // bound on |x - free flight| over the step
  std::vector<double> reach;        // bound on the path length over the step

  // wall planes the surface of a sphere may reach, per dimension
  double lo[3], hi[3];
  int lo_face[3], hi_face[3];

  int find(int);
  void unite(int, int);
  double min_free_distance(int, int, double) const;
  double next_wall(const double *, const double *, const double *, double, double,
                   const int *, int &, int &) const;
  void integrate_free(int, double);
  void integrate_cluster(std::vector<int> &);
  void sum_stats();
};

}    // namespace LAMMPS_NS

#endif
#endif
