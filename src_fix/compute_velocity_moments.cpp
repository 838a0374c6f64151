/* ----------------------------------------------------------------------
   Compute velocity/moments. See compute_velocity_moments.h and
   doc/compute_velocity_moments.md.
------------------------------------------------------------------------- */

#include "compute_velocity_moments.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "update.h"

#include <mpi.h>

using namespace LAMMPS_NS;

/* ----------------------------------------------------------------------
   compute ID group velocity/moments
------------------------------------------------------------------------- */

ComputeVelocityMoments::ComputeVelocityMoments(LAMMPS *lmp, int narg, char **arg) :
    Compute(lmp, narg, arg), local(nullptr)
{
  if (narg != 3)
    error->all(FLERR, "Illegal compute velocity/moments command: expected "
               "'compute ID group-ID velocity/moments' (no arguments), got {} argument(s) "
               "after the style", narg - 3);
  ncomp = domain->dimension;
  vector_flag = 1;
  size_vector = 4 * ncomp;
  extvector = 1;
  vector = new double[size_vector];
  local = new double[size_vector];
}

ComputeVelocityMoments::~ComputeVelocityMoments()
{
  delete[] vector;
  delete[] local;
}

/* ----------------------------------------------------------------------
   vector[4 d + k - 1] = sum over the group's atoms of v_d^k, k = 1..4,
   d = 0 (x), 1 (y), 2 (z, in 3D)
------------------------------------------------------------------------- */

void ComputeVelocityMoments::compute_vector()
{
  invoked_vector = update->ntimestep;
  for (int i = 0; i < size_vector; i++) local[i] = 0.0;
  double **v = atom->v;
  int *mask = atom->mask;
  const int nlocal = atom->nlocal;
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    for (int d = 0; d < ncomp; d++) {
      const double u = v[i][d];
      const double u2 = u * u;
      double *s = local + 4 * d;
      s[0] += u;
      s[1] += u2;
      s[2] += u2 * u;
      s[3] += u2 * u2;
    }
  }
  MPI_Allreduce(local, vector, size_vector, MPI_DOUBLE, MPI_SUM, world);
}
