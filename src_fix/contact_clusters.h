/* -*- c++ -*- ----------------------------------------------------------
   The contact clusters of fix nve/subcycle over a span: the least set of
   joined interacting pairs closed under "may touch", with the search ahead
   that draws the decisions of the pairs whose encounter begins within the
   step. It reads the fix's per-atom state (positions at the step start,
   velocities, accelerations, partners) and raises its bounds (travel,
   deviation, search_travel; fix_nve_subcycle.h defines them).
   Documentation: doc/fix_nve_subcycle.md
------------------------------------------------------------------------- */

#ifndef LMP_CONTACT_CLUSTERS_H
#define LMP_CONTACT_CLUSTERS_H

#include "cell_list.h"
#include "partner_table.h"
#include "pointers.h"

#include <vector>

namespace LAMMPS_NS {

class FixNVESubcycle;

class ContactClusters {
 public:
  explicit ContactClusters(FixNVESubcycle &fix);

  // the clusters of a span of length dt (the first nclusters of clusters,
  // members sorted by ID) and the atoms whose partners may not be on this rank
  void build(double dt);
  // the joining test of atoms i and j (contact distance R, squared distance
  // distsq at the span start) over T; dmin: their free-flight distance, NaN
  // until computed
  bool may_touch(int i, int j, double R, double distsq, double T, double &dmin) const;
  double memory_usage() const;

  std::vector<std::vector<int>> clusters;    // the first nclusters are this span's
  int nclusters = 0;
  std::vector<double> missing;    // > 0: a partner of the atom may not be on this rank
                                  // (the ghost cutoff it needs; INFINITY: one is not)

 private:
  FixNVESubcycle &fix;
  Atom *&atom;
  Domain *&domain;
  Comm *&comm;
  Update *&update;
  Error *&error;
  MPI_Comm &world;
  class PairHarmonicStochastic *&pair;
  PartnerTable &partners;
  const bool &partners_indexed;
  const double &vicinity, &min_radius, &max_radius;
  const bool &moved;
  double &travel_max;
  const std::vector<double> &vel, &acc, &x0;
  std::vector<double> &travel, &deviation, &span_path, &search_travel, &search_travel_before;

  std::vector<int> parent;            // union-find of clusters
  std::vector<int> raised;            // the atoms whose search_travel was raised
  CellList cells;                     // the search's cell list over all atoms
  int cells_built = 0;
  std::vector<char> seeker;    // atoms that may have a pair to draw ahead
  std::vector<int> seekers;
  std::vector<int> reachers;   // atoms that can be the other atom of a seeker's pair
  double smax = 0.0;           // the largest distance an atom has moved since the step start
  std::vector<char> involved;        // the atom is in a candidate pair
  std::vector<int> root_of, slot;    // cluster root of an atom; root -> its cluster

  // the interacting pairs that may join a cluster: their smallest free-flight
  // distance over the step (computed at most once per step, NaN until then)
  // and squared distance at the step start
  struct Candidate {
    int i, j;
    double R, dmin, distsq;
  };
  std::vector<Candidate> joinable;
  std::vector<int> involved_atoms;    // the atoms of candidates, ascending index
  std::vector<char> grown;            // close: bounds raised since the last test
  std::vector<int> grown_atoms;
  int ntested = 0;                    // candidates tested at least once

  int find(int);
  void unite(int, int);
  double min_free_distance(int, int, double) const;
  void close(double dt);
  void draw_ahead(const std::vector<int> *from);
  double moved_by(int i) const;
  void build_cells();
  void candidate(int i, int j, const std::vector<int> *from);
  void search_from_seekers(double full, double amax, const std::vector<int> *from);
};

}    // namespace LAMMPS_NS

#endif
