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
  struct Event;

 protected:
  int substeps;    // RK4 sub-steps per contact time t_c = pi sqrt(mu / K)

  class PairHarmonicStochastic *pair;
  class FixWallImpulse *walls;
  double vicinity;     // encounter reach F of the pair style
  double min_radius;   // smallest radius of any atom (global)

  double stat[NSTAT];     // this rank's share (sums) or value (maxima)
  double total[NSTAT];    // summed / maximised over ranks
  bigint total_step;

  // per atom, local and ghost, for one step (kept between steps: no allocation
  // once they have grown to the largest count of atoms)
  std::vector<double> vel, acc;    // velocity and constant acceleration f/m
  std::vector<int> npartner;       // interacting encounters of each atom
  std::vector<tagint> partner_tag;     // their partners' IDs, MAXPARTNER slots per atom
  std::vector<int> partner_index;      // the partners' indices (-1: not on this rank)
  std::vector<int> parent;             // union-find of clusters
  std::vector<double> deviation;    // bound on |x - free flight| over the step
  std::vector<double> reach;        // bound on the path length over the step
  std::vector<char> missing;        // a partner of the atom is not on this rank
  std::vector<char> involved;       // the atom is in a candidate pair
  std::vector<char> in_cluster;
  std::vector<int> root_of, slot;    // cluster root of an atom; root -> its cluster

  // the interacting pairs that may join a cluster: their smallest free-flight
  // distance over the step (computed at most once per step, NaN until then),
  // squared distance at the step start and the sum of their path bounds
  struct Candidate {
    int i, j;
    double R, dmin, distsq, reach;
  };
  std::vector<Candidate> joinable;
  std::vector<int> involved_atoms;    // the atoms of candidates, ascending index
  std::vector<std::vector<int>> clusters;    // the first nclusters are this step's
  int nclusters;

  // scratch of one cluster integration
  std::vector<double> work;
  std::vector<int> wall_reach;
  std::vector<Member> cluster_members;
  std::vector<Link> cluster_links;
  std::vector<Event> cluster_events;

  // wall planes the surface of a sphere may reach, per dimension
  double lo[3], hi[3];
  int lo_face[3], hi_face[3];

  int find(int);
  void unite(int, int);
  double min_free_distance(int, int, double) const;
  double next_wall(const double *, const double *, const double *, double, double,
                   const int *, int &, int &) const;
  bool near_wall(const double *, double) const;
  void integrate_free(int, double);
  void build_clusters(double);
  template <int D, int NM> void integrate_cluster(std::vector<int> &);
  void sum_stats();
};

}    // namespace LAMMPS_NS

#endif
#endif
