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
#include "partner_table.h"

#include "cell_list.h"
#include "contact_clusters.h"

#include <string>
#include <utility>
#include <vector>

namespace LAMMPS_NS {

template <int D, int NM> class ClusterIntegrator;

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
  // largest step-safety ratio, binary contacts solved exactly, contacts of
  // encounters that began within the same step (drawn ahead), spans split in
  // two because a cluster grew too large or too wide for the ghost atoms,
  // encounters begun and ended within a step, encounters that ended and began
  // anew within a step (count_passes)
  enum {
    CONTACTS = 0,
    SUBSTEPS,
    CLUSTERS,
    LARGEST_CLUSTER,
    WALL_HITS,
    CONTACT_TIME,
    PENETRATION,
    SAFETY,
    EXACT_CONTACTS,
    ANTICIPATED,
    SPLITS,
    PASSES,
    RENEWED,
    NSTAT
  };

  struct Member;
  struct Link;
  // what happens to a cluster at an event: nothing (the span's end), a link's
  // entry into contact or exit from it, a member's hit on a wall plane
  enum class EventKind { NONE, LINK, WALL };
  struct Event;

  // knots of an atom's path per step (count_passes); beyond, the last is replaced
  static constexpr int MAX_KNOTS = 8;

 protected:
  int substeps;        // RK4 sub-steps per contact time t_c = pi sqrt(mu / K)
  int binary_exact;    // 1: a binary contact away from walls is solved exactly

  class PairHarmonicStochastic *pair;
  class FixWallImpulse *walls;
  double vicinity;     // the vicinity factor F of the pair style
  double min_radius;   // smallest radius of any atom (global)
  double max_radius;   // largest radius of any atom (global)

  double stat[NSTAT];     // this rank's share (sums) or value (maxima)
  double total[NSTAT];    // summed / maximised over ranks
  bigint total_step;

  // per atom, local and ghost, for one step (kept between steps: no allocation
  // once they have grown to the largest count of atoms)
  std::vector<double> vel, acc;    // velocity and constant acceleration f/m
  // interacting encounters of each atom: count, partners' IDs and indices
  // (-1: not on this rank); the pair style fills the local atoms' rows
  PartnerTable partners;
  bool partners_indexed = false;       // the local rows' indices are the pair pass's
  // The per-atom bounds of a span (the whole step, or a part of it once
  // halved; local and ghost atoms), one name each; doc/fix_nve_subcycle.md
  // calls deviation, travel and search_travel D, T and A:
  //   span_path      bound on the length of the atom's path over the span:
  //                  |v| h + |a| h^2 / 2 before the integration; after a
  //                  cluster's, from the speeds its members passed through
  //   step_path      the length of the path over the whole step: the sum of
  //                  its spans' span_path (the check of the step's length and
  //                  count_passes; sent with the ghosts' paths)
  //   travel         T: bound on the distance from the span-start position at
  //                  any time of the span (span_path in free flight, a wall hit
  //                  keeping the speed; v_cap h for a cluster member)
  //   deviation      D: bound on the distance from the free-flight parabola of
  //                  the span start at any time of the span
  //   search_travel  A: the travel the search ahead assumed (draw_ahead draws
  //                  the pairs closer than r_i + r_j + A_i + A_j); raised to
  //                  1.1 T for an atom whose T exceeds it
  std::vector<double> span_path, step_path, travel, deviation, search_travel;
  double travel_max = 0.0;                   // the largest travel of all atoms of all ranks
  std::vector<double> search_travel_before;  // search_travel before it was last raised
  bool moved = false;          // whether the span begins after the step start
  std::vector<double> x0;      // positions of local and ghost atoms at the step start

  // The path of every atom over the step, for counting the encounters that
  // begin and end within it (count_passes): the step start (x0, vel0), knots
  // where its motion leaves its parabola (a wall hit, a contact's entry or
  // exit), and the step end (x1, v1). Between two knots the atom flies its
  // parabola, or, if it was in contact, follows the cubic Hermite curve of the
  // two knots' positions and velocities. The local atoms' knots are recorded
  // by the integration, the ghosts' sent with their end states.
  struct Knot {
    double t;                   // time from the step start
    double x[3], vin[3], vout[3];
    int contact;                // 1: the piece that ends here was in contact
  };
  std::vector<Knot> knots;               // MAX_KNOTS per atom
  std::vector<int> nknot;
  std::vector<int> tail_contact;         // the piece that ends at the step end was in contact
  std::vector<double> vel0, x1, v1;      // velocities at the step start; end state
  double span_start = 0.0;               // the time of the current span from the step start
  CellList pass_cells;                   // cell list of count_passes, over x0, and
  std::vector<std::pair<int, int>> own_shell;    // its pairs, when the pair style's are stale
  std::vector<char> simple;             // count_passes: no knot, one parabola over the step
  std::vector<int> fast, others;         // simple atoms of long paths; the atoms not simple
  const double *xend = nullptr, *vend = nullptr;    // end states of local and ghost atoms
  void record_knot(int i, double t, const double *x, const double *vin, const double *vout,
                   int contact);
  void count_passes(double);
  void gather_end_states();
  double end_distsq(int, int) const;
  void found_pass(int, int, int, bool);
  void simple_pass(int, int, double, double);
  int count_entries(int, int, double, bool, bool, double) const;
  void piece_poly(int, int, double, double (*)[3]) const;
  // a span whose largest cluster has more atoms than this (or reaches beyond
  // the ghost cutoff) is halved, at most MAX_SPLIT times
  static constexpr int SPLIT_SIZE = 16, MAX_SPLIT = 4;
  enum { COMM_STEP, COMM_STATE, COMM_PATH };
  int comm_mode;    // forward communication: the step's data, or mid-step positions
  std::vector<char> in_cluster;       // the atom is in one of the span's clusters
  // the clustering of the span (contact_clusters.h)
  friend class ContactClusters;
  ContactClusters clustering;

  // scratch of one cluster integration
  std::vector<double> work;
  std::vector<int> wall_reachable;    // per member: the wall planes within its travel
  std::vector<Member> cluster_members;
  std::vector<Link> cluster_links;
  std::vector<Event> cluster_events;
  std::vector<int> member_contacts;    // per member: its links in contact

  // wall planes the surface of a sphere may reach, per dimension
  double lo[3], hi[3];
  int lo_face[3], hi_face[3];

  double next_wall(const double *, const double *, const double *, double, double,
                   const int *, int &, int &) const;
  bool near_wall(const double *, double) const;
  void integrate_free(int, double);
  // the integration of one cluster (cluster_integrator.h)
  template <int D, int NM> friend class ClusterIntegrator;
  void integrate_span(double, int);
  void span_bounds(double);
  bool needs_halving();
  void halve_span(double, int);
  void integrate_atoms(double);
  double start_distsq(int, int) const;
  void sum_stats();
};

}    // namespace LAMMPS_NS

#endif
#endif
