/* -*- c++ -*- ----------------------------------------------------------
   Compute velocity/moments: the sums over the group's atoms of v_d^k,
   k = 1..4, for each velocity component d, as one global vector: the
   moments of the velocity distribution at every row of walls.csv (its
   excess kurtosis, the relaxation from the +-v0 start). What compute reduce
   of atom-style variables gives, at a small part of its cost (0.009 s against
   0.21 s of the loop for 5000 rows of 400 atoms). Documentation:
   doc/compute_velocity_moments.md
------------------------------------------------------------------------- */

#ifdef COMPUTE_CLASS
// clang-format off
ComputeStyle(velocity/moments,ComputeVelocityMoments);
// clang-format on
#else

#ifndef LMP_COMPUTE_VELOCITY_MOMENTS_H
#define LMP_COMPUTE_VELOCITY_MOMENTS_H

#include "compute.h"

namespace LAMMPS_NS {

class ComputeVelocityMoments : public Compute {
 public:
  ComputeVelocityMoments(class LAMMPS *, int, char **);
  ~ComputeVelocityMoments() override;
  void init() override {}
  void compute_vector() override;

 private:
  int ncomp;       // velocity components: the box's dimension
  double *local;   // this rank's sums, 4 per component
};

}    // namespace LAMMPS_NS

#endif
#endif
