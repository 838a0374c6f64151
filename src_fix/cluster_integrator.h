/* -*- c++ -*- ----------------------------------------------------------
   The integration of one contact cluster of fix nve/subcycle over a span:
   analytic jumps between events while no pair overlaps, the exact binary
   contact where nothing else can happen meanwhile, RK4 sub-steps of
   t_c / substeps while pairs overlap, each event (contact entry or exit, wall
   hit) located inside its sub-step. Members sorted by ID, so every rank that
   integrates the cluster gets the same numbers.
   D = the dimension: in 2D the z components (zero) are not carried.
   NM = the number of members if known at compile time (2: a binary contact,
   the usual cluster, whose loops the compiler then unrolls), else 0.
   Documentation: doc/fix_nve_subcycle.md
------------------------------------------------------------------------- */

#ifndef LMP_CLUSTER_INTEGRATOR_H
#define LMP_CLUSTER_INTEGRATOR_H

#include "fix_nve_subcycle.h"

#include <cmath>
#include <vector>

namespace LAMMPS_NS {

/* per-cluster arrays of fix nve/subcycle */
struct FixNVESubcycle::Member {
  int index;    // atom index (local or ghost)
  double m, radius;
  int walled;    // in the group of fix wall/impulse
};

struct FixNVESubcycle::Link {
  int a, b;    // member indices, tag of a < tag of b
  double R, k;
  int active;     // 1 while the pair overlaps (force on)
  int fresh;      // 1: an encounter drawn ahead (outside the vicinity at the step start)
  int touched;    // 1 once a contact began within the step
};

struct FixNVESubcycle::Event {
  EventKind kind;
  int id, dim, side;    // link, or member, dimension and side (-1 lower, 1 upper) of a wall
};

template <int D, int NM> class ClusterIntegrator {
 public:
  // the cluster of the atom indices `atoms` (sorted by ID) over a span of
  // length T; its scratch arrays are the fix's (grown once)
  ClusterIntegrator(FixNVESubcycle &fix, std::vector<int> &atoms, double T);
  // integrate it over the span, its local members' positions, velocities and
  // span_path written back
  void run();

 private:
  using Member = FixNVESubcycle::Member;
  using Link = FixNVESubcycle::Link;
  using Event = FixNVESubcycle::Event;
  using EventKind = FixNVESubcycle::EventKind;

  FixNVESubcycle &fix;
  Atom *atom;
  std::vector<int> &atoms;
  const double T;
  const int nlocal;
  tagint *tag;
  const int nmembers;    // the number of members (NM if known, see size())
  double *stat;
  FixWallImpulse *walls;
  PairHarmonicStochastic *pair;
  const double *lo, *hi;
  const int *lo_face, *hi_face;

  // the state X, V and the constant accelerations A of the members (D per
  // member), the end of a trial sub-step X1, V1 and of a bracketing one Xa,
  // Va, RK4's stages k1-k4 and Y; per member its largest squared speed and
  // velocity change of a sub-step, and alone_for's speed bounds
  double *X, *V, *A, *X1, *V1, *Xa, *Va, *k1, *k2, *k3, *k4, *Y, *vmax2, *dvmax2, *bound;
  std::vector<Member> &mem;
  std::vector<Link> &links;
  std::vector<Event> &candidates;    // the events that may happen: every link, the walls within reach
  std::vector<int> &mcontact;        // per member: its links in contact
  int *reachable;                    // per member: the 6 wall planes within its travel
  const Link *L = nullptr;
  const Member *M = nullptr;
  const Event *E = nullptr;
  int nlink = 0, ncand = 0;
  double hsub = INFINITY;    // the RK4 sub-step: t_c / substeps of the stiffest link
  bool linear = true;        // no relative acceleration over the span (a uniform field)
  int nactive = 0;           // links in contact
  bool owner;                // the cluster's first member is local: its counts are this rank's
  double t = 0.0;            // the time reached in the span
  // the link whose exact contact ended last, at the contact distance: an entry
  // found for it at once (round-off of a grazing exit) is none
  int exited = -1;

  int size() const { return NM > 0 ? NM : nmembers; }
  void load_members();
  int member_of(int i) const;
  void add_link(int p, int q, int fresh);
  void find_links();
  void find_events();
  void knot(int p, double when, const double *vin, int contact);
  inline void accel(const double *P, double *out) __attribute__((always_inline));
  void rk4(const double *X0, const double *V0, double h, double *Xo, double *Vo);
  double gap(const Event &e, const double *P) const;
  void apply(const Event &e, double when);
  void track_penetration(const double *X0, const double *V0, const double *Xe, const double *Ve,
                         double h);
  void sample_speeds();
  bool alone_for(int li, double speed, double within);
  void jump(int li, double within, const double *prel, const double *urel);
  void finish_rest(double rest);
  void free_flight(double rest);
  bool exact_entry(const Event &next, double s);
  bool continue_orbit(double rest);
  void substep(double rest);
  double locate(const Event &e, double htrial, double g1);
  void finish();
};

}    // namespace LAMMPS_NS

#endif
