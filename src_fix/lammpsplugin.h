/* -*- c++ -*- ----------------------------------------------------------
   Plugin ABI of LAMMPS (PLUGIN package), written for this project because
   the PyPI wheel of LAMMPS ships no lammpsplugin.h. It declares only the
   C structure and callback types that LAMMPS's plugin loader passes to
   lammpsplugin_init(); their layout must match LAMMPS's plugin.cpp.
------------------------------------------------------------------------- */

#ifndef LMP_RAREFIED_LAMMPSPLUGIN_H
#define LMP_RAREFIED_LAMMPSPLUGIN_H

#ifdef __cplusplus
extern "C" {
#endif

// pair, bond, ... and command styles are created as factory(lmp)
typedef void *(lammpsplugin_factory1)(void *);
// fix, compute and region styles are created as factory(lmp, narg, arg)
typedef void *(lammpsplugin_factory2)(void *, int, char **);

typedef struct {
  const char *version;    // LAMMPS version string the plugin was built for
  const char *style;      // "pair", "fix", ...
  const char *name;       // style name as used in input scripts
  const char *info;       // one-line description printed on load
  const char *author;
  union {
    lammpsplugin_factory1 *v1;
    lammpsplugin_factory2 *v2;
  } creator;
  void *handle;    // DSO handle, used by LAMMPS for reference counting
} lammpsplugin_t;

typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);

// the one symbol LAMMPS looks up; the plugin is built with hidden visibility
__attribute__((visibility("default"))) void lammpsplugin_init(void *lmp, void *handle,
                                                              void *regfunc);

#ifdef __cplusplus
}
#endif

#endif
