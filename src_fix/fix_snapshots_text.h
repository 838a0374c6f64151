/* -*- c++ -*- ----------------------------------------------------------
   Fix snapshots/text: snapshots of per-atom values in the text format of
   dump custom with dump_modify sort id time yes (a LAMMPS dump, read by
   MDAnalysis, OVITO and others), every N steps from a first step to a last
   one, each double written as the shortest decimal that reads back as the
   same double. Dump custom with format float %.17g gives the same doubles,
   at about three times the cost (0.19 s of a 1.2 s run of fix nve/subcycle);
   the LAMMPS wheel ships no dump.h, so this is a fix, not a dump style.
   Documentation: doc/fix_snapshots_text.md
------------------------------------------------------------------------- */

#ifdef FIX_CLASS
// clang-format off
FixStyle(snapshots/text,FixSnapshotsText);
// clang-format on
#else

#ifndef LMP_FIX_SNAPSHOTS_TEXT_H
#define LMP_FIX_SNAPSHOTS_TEXT_H

#include "fix.h"

#include <string>
#include <vector>

namespace LAMMPS_NS {

class FixSnapshotsText : public Fix {
 public:
  FixSnapshotsText(class LAMMPS *, int, char **);
  ~FixSnapshotsText() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void end_of_step() override;
  void post_run() override;

 private:
  enum Kind { ID, TYPE, X, Y, Z, VX, VY, VZ, COMPUTE, FIX, VARIABLE };
  struct Column {
    int kind;
    std::string name;    // as given: the column's name in the header
    std::string id;      // compute, fix or variable name
    int index;           // 0: the per-atom vector, k > 0: column k of the array
    class Compute *compute;
    class Fix *fix;
    int ivar;
  };
  std::vector<Column> columns;
  int period;             // N
  bigint first, last;     // the schedule: first, first + N, ... up to last (-1: no end)
  bigint last_written;    // step of the last snapshot written (-1: none)
  FILE *fp;
  std::string header_columns;
  std::vector<double> pack, all, scratch;
  std::vector<int> counts, displs, order;
  std::string text;

  bool on_schedule(bigint step) const;
  void write_snapshot();
};

}    // namespace LAMMPS_NS

#endif
#endif
