/* -*- c++ -*- ----------------------------------------------------------
   Fix wall/impulse: specular, elastic walls that count the impulse 2 m |v_n|
   of every hit, and report the running pressure I_w / (A_w (t - t0)) of each
   face (paper, "Numerical analysis"). Documentation: doc/fix_wall_impulse.md
------------------------------------------------------------------------- */

#ifdef FIX_CLASS
// clang-format off
FixStyle(wall/impulse,FixWallImpulse);
// clang-format on
#else

#ifndef LMP_FIX_WALL_IMPULSE_H
#define LMP_FIX_WALL_IMPULSE_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixWallImpulse : public Fix {
 public:
  FixWallImpulse(class LAMMPS *, int, char **);
  ~FixWallImpulse() override;
  int setmask() override;
  void init() override;
  void post_integrate() override;
  double compute_vector(int) override;
  void write_restart(FILE *) override;
  void restart(char *) override;

  // the wall planes per dimension (an absent face sits at infinity) and their
  // faces (-1 if absent), gathered once when the fix is defined
  struct Planes {
    double lo[3], hi[3];
    int lo_face[3], hi_face[3];
  };
  const Planes &planes() const { return plane; }

  // mirror every atom of the group found beyond a wall plane (offset by its
  // radius) and count the hit; fix nve/subcycle calls it for misplaced atoms
  void reflect_beyond();

  // for fix nve/subcycle, which hits the walls at their exact crossing times
  // inside the step: the record of one hit on face w
  void record_hit(int w, double impulse_given)
  {
    impulse[w] += impulse_given;
    hits[w] += 1.0;
    total_step = -1;
  }
  // 1 while an integrator resolves the hits itself: post_integrate() is idle
  int delegated;

 protected:
  struct Face {
    int dim;         // 0, 1, 2 for x, y, z
    int side;        // -1 lower face (particles kept above), +1 upper face
    double coord;    // wall position
    double area;     // face length (2d) or area (3d), from the box extent
  };
  std::vector<Face> faces;
  Planes plane;
  std::vector<double> impulse;    // accumulated 2 m |v_n| on this rank, per face
  std::vector<double> hits;       // number of hits on this rank, per face
  std::vector<double> total;      // impulse and hits summed over ranks
  bigint total_step;              // step at which total was last summed
  double time_origin;             // simulated time when the fix was defined

  double elapsed_time() const;
  double face_area(int dim) const;
  void sum_over_ranks();
};

}    // namespace LAMMPS_NS

#endif
#endif
