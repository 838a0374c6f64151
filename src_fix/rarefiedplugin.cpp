/* ----------------------------------------------------------------------
   Registration of the styles of the rarefied-gas plugin with LAMMPS:
   pair harmonic/stochastic (with its internal fix STOCHASTIC_ENCOUNTERS),
   fix wall/impulse, fix nve/subcycle and compute velocity/moments. Loaded
   by `plugin load`, or automatically from a folder in LAMMPS_PLUGIN_PATH
   (file name ends in plugin.so).

   Licensed under the GNU General Public License, version 2 or later (see
   LICENSE), as a plugin linked into LAMMPS (GPL-2.0) must be.
------------------------------------------------------------------------- */

#include "lammpsplugin.h"

#include "lammps.h"

#include "compute_velocity_moments.h"
#include "fix_stochastic_encounters.h"
#include "fix_nve_subcycle.h"
#include "fix_wall_impulse.h"
#include "pair_harmonic_stochastic.h"

using namespace LAMMPS_NS;

static Pair *harmonic_stochastic_creator(LAMMPS *lmp)
{
  return new PairHarmonicStochastic(lmp);
}

static Fix *stochastic_encounters_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixStochasticEncounters(lmp, argc, argv);
}

static Fix *nve_subcycle_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixNVESubcycle(lmp, argc, argv);
}

static Fix *wall_impulse_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixWallImpulse(lmp, argc, argv);
}

static Compute *velocity_moments_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new ComputeVelocityMoments(lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  auto register_plugin = (lammpsplugin_regfunc) regfunc;
  lammpsplugin_t plugin;

  // the host's own version string: the wheel ships no version.h
  plugin.version = ((LAMMPS *) lmp)->version;
  plugin.author = "rarefied-gas project";
  plugin.handle = handle;

  plugin.style = "pair";
  plugin.name = "harmonic/stochastic";
  plugin.info = "harmonic/stochastic: stochastic soft-sphere collisions (CI^2 per encounter)";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &harmonic_stochastic_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "STOCHASTIC_ENCOUNTERS";
  plugin.info = "STOCHASTIC_ENCOUNTERS: per-atom encounter state of harmonic/stochastic";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &stochastic_encounters_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "wall/impulse";
  plugin.info = "wall/impulse: elastic walls counting impulse, hits and pressure";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &wall_impulse_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = "nve/subcycle";
  plugin.info = "nve/subcycle: large steps, every contact resolved inside the step";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &nve_subcycle_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "compute";
  plugin.name = "velocity/moments";
  plugin.info = "velocity/moments: sums of v_d^k, k = 1..4, over the group's atoms";
  plugin.creator.v2 = (lammpsplugin_factory2 *) &velocity_moments_creator;
  (*register_plugin)(&plugin, lmp);
}
