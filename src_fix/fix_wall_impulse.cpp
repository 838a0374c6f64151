/* ----------------------------------------------------------------------
   Fix wall/impulse. See fix_wall_impulse.h and doc/fix_wall_impulse.md.
------------------------------------------------------------------------- */

#include "fix_wall_impulse.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "modify.h"
#include "update.h"

#include <cmath>
#include <cstring>
#include <string>

using namespace LAMMPS_NS;
using namespace FixConst;

static const char *const FACE_NAMES[6] = {"xlo", "xhi", "ylo", "yhi", "zlo", "zhi"};

/* ----------------------------------------------------------------------
   fix ID group wall/impulse face coord [face coord ...]
------------------------------------------------------------------------- */

FixWallImpulse::FixWallImpulse(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), delegated(0), total_step(-1), time_origin(0.0)
{
  if (narg < 4)
    error->all(FLERR,
               "Fix wall/impulse needs at least one face and its coordinate: "
               "fix ID group wall/impulse face coord [face coord ...]");

  int seen[6] = {0, 0, 0, 0, 0, 0};
  int iarg = 3;
  while (iarg < narg) {
    int which = -1;
    for (int n = 0; n < 6; n++)
      if (strcmp(arg[iarg], FACE_NAMES[n]) == 0) which = n;
    if (which < 0)
      error->all(FLERR, "Unknown fix wall/impulse face: {} (allowed: xlo xhi ylo yhi zlo zhi)",
                 arg[iarg]);
    if (iarg + 2 > narg)
      error->all(FLERR, "Fix wall/impulse face {} needs a coordinate or EDGE", arg[iarg]);
    if (seen[which]) error->all(FLERR, "Fix wall/impulse face {} given twice", arg[iarg]);
    seen[which] = 1;

    Face face;
    face.dim = which / 2;
    face.side = (which % 2) ? 1 : -1;
    if (face.dim == 2 && domain->dimension == 2)
      error->all(FLERR, "Fix wall/impulse cannot use face {} in a 2d simulation", arg[iarg]);
    if (domain->periodicity[face.dim])
      error->all(FLERR, "Fix wall/impulse cannot be used in periodic dimension {}",
                 "xyz"[face.dim]);

    if (strcmp(arg[iarg + 1], "EDGE") == 0)
      face.coord = (face.side < 0) ? domain->boxlo[face.dim] : domain->boxhi[face.dim];
    else
      face.coord = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
    face.area = 0.0;
    faces.push_back(face);
    iarg += 2;
  }

  for (int d = 0; d < 3; d++) {
    plane.lo[d] = -INFINITY;
    plane.hi[d] = INFINITY;
    plane.lo_face[d] = plane.hi_face[d] = -1;
  }
  for (std::size_t w = 0; w < faces.size(); w++) {
    const int d = faces[w].dim;
    if (faces[w].side < 0) {
      plane.lo[d] = faces[w].coord;
      plane.lo_face[d] = w;
    } else {
      plane.hi[d] = faces[w].coord;
      plane.hi_face[d] = w;
    }
  }

  const int nface = faces.size();
  impulse.assign(nface, 0.0);
  hits.assign(nface, 0.0);
  total.assign(2 * nface, 0.0);

  vector_flag = 1;
  size_vector = 3 * nface;
  global_freq = 1;
  // impulse and hits are extensive, the running pressure is intensive
  extvector = -1;
  extlist = new int[size_vector];
  for (int w = 0; w < nface; w++) {
    extlist[3 * w] = 1;
    extlist[3 * w + 1] = 1;
    extlist[3 * w + 2] = 0;
  }
  restart_global = 1;

  time_origin = elapsed_time();
}

/* ---------------------------------------------------------------------- */

FixWallImpulse::~FixWallImpulse()
{
  delete[] extlist;
}

/* ---------------------------------------------------------------------- */

int FixWallImpulse::setmask()
{
  return POST_INTEGRATE;
}

/* ---------------------------------------------------------------------- */

void FixWallImpulse::init()
{
  // fix nve/subcycle hits the walls itself, at the exact crossing times
  delegated = modify->get_fix_by_style("^nve/subcycle$").empty() ? 0 : 1;
  for (auto &face : faces) face.area = face_area(face.dim);
}

/* ----------------------------------------------------------------------
   reflect like fix wall/reflect, but at the face offset by the radius, and
   count the impulse: the half-step velocity of velocity Verlet is reversed,
   so momentum balance holds exactly (doc/model.md section 2)
------------------------------------------------------------------------- */

void FixWallImpulse::post_integrate()
{
  if (!delegated) reflect_beyond();
}

/* ----------------------------------------------------------------------
   one pass over the atoms against the planes per dimension: most atoms touch
   no wall, and cost a few compares
------------------------------------------------------------------------- */

void FixWallImpulse::reflect_beyond()
{
  double **x = atom->x;
  double **v = atom->v;
  double *radius = atom->radius;
  double *rmass = atom->rmass;
  double *mass = atom->mass;
  int *type = atom->type;
  int *mask = atom->mask;
  const int nlocal = atom->nlocal;
  const int ndim = domain->dimension;
  const double *lo = plane.lo, *hi = plane.hi;
  const int *lo_face = plane.lo_face, *hi_face = plane.hi_face;

  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    const double rad = radius ? radius[i] : 0.0;
    for (int d = 0; d < ndim; d++) {
      const double lo_contact = lo[d] + rad;
      const double hi_contact = hi[d] - rad;
      const double xd = x[i][d];
      int w;
      double outward;    // the velocity component away from the wall
      if (xd < lo_contact) {
        x[i][d] = lo_contact + (lo_contact - xd);
        w = lo_face[d];
        outward = v[i][d];
      } else if (xd > hi_contact) {
        x[i][d] = hi_contact - (xd - hi_contact);
        w = hi_face[d];
        outward = -v[i][d];
      } else {
        continue;
      }
      // the momentum the wall gives: 2 m |v_n| for a particle arriving at it;
      // signed, so that one found inside the contact zone moving away (placed
      // there) keeps the momentum balance exact
      const double m = rmass ? rmass[i] : mass[type[i]];
      impulse[w] -= 2.0 * m * outward;
      hits[w] += 1.0;
      v[i][d] = -v[i][d];
    }
  }
  total_step = -1;
}

/* ----------------------------------------------------------------------
   face length (2d) or area (3d): the box extent along the other dimensions
------------------------------------------------------------------------- */

double FixWallImpulse::face_area(int dim) const
{
  double area = 1.0;
  for (int d = 0; d < domain->dimension; d++)
    if (d != dim) area *= domain->prd[d];
  return area;
}

/* ---------------------------------------------------------------------- */

double FixWallImpulse::elapsed_time() const
{
  return update->atime + (double) (update->ntimestep - update->atimestep) * update->dt;
}

/* ---------------------------------------------------------------------- */

void FixWallImpulse::sum_over_ranks()
{
  const int nface = faces.size();
  std::vector<double> local(2 * nface);
  for (int w = 0; w < nface; w++) {
    local[2 * w] = impulse[w];
    local[2 * w + 1] = hits[w];
  }
  MPI_Allreduce(local.data(), total.data(), 2 * nface, MPI_DOUBLE, MPI_SUM, world);
  total_step = update->ntimestep;
}

/* ----------------------------------------------------------------------
   3 values per face, in the order given: impulse, hits, running pressure
------------------------------------------------------------------------- */

double FixWallImpulse::compute_vector(int n)
{
  if (total_step != update->ntimestep) sum_over_ranks();
  const int w = n / 3;
  const int which = n % 3;
  if (which == 0) return total[2 * w];
  if (which == 1) return total[2 * w + 1];

  // before the first run init() has not set the area yet
  const double area = faces[w].area > 0.0 ? faces[w].area : face_area(faces[w].dim);
  const double duration = elapsed_time() - time_origin;
  if (duration <= 0.0) return 0.0;
  return total[2 * w] / (area * duration);
}

/* ----------------------------------------------------------------------
   global restart: time origin, then impulse and hits per face summed over
   ranks (called on all ranks)
------------------------------------------------------------------------- */

void FixWallImpulse::write_restart(FILE *fp)
{
  const int nface = faces.size();
  sum_over_ranks();
  if (comm->me == 0) {
    std::vector<double> list;
    list.push_back(nface);
    list.push_back(time_origin);
    for (int w = 0; w < nface; w++) {
      list.push_back(2 * faces[w].dim + (faces[w].side > 0 ? 1 : 0));
      list.push_back(total[2 * w]);
      list.push_back(total[2 * w + 1]);
    }
    int size = list.size() * sizeof(double);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(list.data(), sizeof(double), list.size(), fp);
  }
}

/* ---------------------------------------------------------------------- */

void FixWallImpulse::restart(char *buf)
{
  auto *list = (double *) buf;
  const int nface = static_cast<int>(list[0]);
  std::string stored, given;
  for (int n = 0; n < nface; n++) stored += std::string(" ") + FACE_NAMES[(int) list[2 + 3 * n]];
  for (const auto &face : faces) given += std::string(" ") + FACE_NAMES[2 * face.dim + (face.side > 0)];
  time_origin = list[1];
  // each face takes the totals of the same face in the file, in whatever order given
  for (std::size_t w = 0; w < faces.size(); w++) {
    const int which = 2 * faces[w].dim + (faces[w].side > 0 ? 1 : 0);
    int found = -1;
    for (int n = 0; n < nface; n++)
      if ((int) list[2 + 3 * n] == which) found = n;
    if (found < 0 || nface != (int) faces.size())
      error->all(FLERR,
                 "Fix wall/impulse {} restarted with faces{}, but the restart file has faces{}", id,
                 given, stored);
    // the totals live on rank 0 only, so that the sum over ranks stays right
    impulse[w] = (comm->me == 0) ? list[3 + 3 * found] : 0.0;
    hits[w] = (comm->me == 0) ? list[4 + 3 * found] : 0.0;
  }
  total_step = -1;
}
