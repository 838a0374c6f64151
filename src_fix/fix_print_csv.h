/* -*- c++ -*- ----------------------------------------------------------
   Fix print/csv: one CSV row of global values every N steps, as fix print
   with $(...) substitutions writes it, but each value read directly from its
   compute, fix or variable (no parsing of the line at every row) and written
   as the shortest decimal that reads back as the same double. At a row
   every 2 steps this was 0.15 s of a 1.2 s run of fix nve/subcycle with fix
   print, 0.02 s with this fix. Documentation: doc/fix_print_csv.md
------------------------------------------------------------------------- */

#ifdef FIX_CLASS
// clang-format off
FixStyle(print/csv,FixPrintCSV);
// clang-format on
#else

#ifndef LMP_FIX_PRINT_CSV_H
#define LMP_FIX_PRINT_CSV_H

#include "fix.h"

#include <string>
#include <vector>

namespace LAMMPS_NS {

class FixPrintCSV : public Fix {
 public:
  FixPrintCSV(class LAMMPS *, int, char **);
  ~FixPrintCSV() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void end_of_step() override;
  void post_run() override;

 private:
  enum Kind { STEP, TIME, DT, COMPUTE, FIX, VARIABLE };
  struct Value {
    int kind;
    std::string name;    // as given, for the error messages
    std::string id;      // compute, fix or variable name
    int index;           // 0: the scalar, k > 0: element k of the vector
    class Compute *compute;
    class Fix *fix;
    int ivar;
  };
  std::vector<Value> values;
  FILE *fp;
  std::string buffer;     // rows not yet written to the file (rank 0)
  bigint last_row;        // step of the last row written (-1: none)

  void write_row();
  void flush();
};

}    // namespace LAMMPS_NS

#endif
#endif
