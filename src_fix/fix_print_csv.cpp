/* ----------------------------------------------------------------------
   Fix print/csv. See fix_print_csv.h and doc/fix_print_csv.md.
------------------------------------------------------------------------- */

#include "fix_print_csv.h"

#include "shortest_text.h"
#include "value_reference.h"

#include "comm.h"
#include "compute.h"
#include "error.h"
#include "input.h"
#include "modify.h"
#include "update.h"
#include "utils.h"
#include "variable.h"

#include <cerrno>
#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

// rows are written to the file in pieces of about this size, and at the end
// of every run command
constexpr std::size_t FLUSH_BYTES = 1 << 16;

const char *const VALUES_ALLOWED = "step, time, dt, c_ID, c_ID[I], f_ID, f_ID[I] or v_name";

}    // namespace

/* ----------------------------------------------------------------------
   fix ID group print/csv N value ... file FILE [title TEXT]
------------------------------------------------------------------------- */

FixPrintCSV::FixPrintCSV(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), fp(nullptr), last_row(-1)
{
  if (narg < 5)
    error->all(FLERR, "Fix print/csv needs: fix ID group print/csv N value ... file FILE "
                      "[title TEXT]");
  nevery = utils::inumeric(FLERR, arg[3], false, lmp);
  if (nevery <= 0)
    error->all(FLERR, "Fix print/csv: N = {} must be a positive number of steps", arg[3]);

  std::string file, title;
  bool has_title = false;
  for (int iarg = 4; iarg < narg; iarg++) {
    const std::string word = arg[iarg];
    if (word == "file" || word == "title") {
      if (iarg + 1 >= narg) error->all(FLERR, "Fix print/csv: keyword {} needs a value", word);
      if (word == "file")
        file = arg[++iarg];
      else
        title = arg[++iarg], has_title = true;
      continue;
    }
    Value v{STEP, word, "", 0, nullptr, nullptr, -1};
    ValueReference ref;
    const ReferenceParse parsed = parse_reference(word, ref);
    if (word == "step") {
      v.kind = STEP;
    } else if (word == "time") {
      v.kind = TIME;
    } else if (word == "dt") {
      v.kind = DT;
    } else if (parsed != ReferenceParse::NONE) {
      if (parsed == ReferenceParse::BAD_FORM)
        error->all(FLERR, "Fix print/csv: value {} is not one of {}", word, VALUES_ALLOWED);
      if (parsed == ReferenceParse::BAD_INDEX)
        error->all(FLERR, "Fix print/csv: index in {} must be an integer of 1 or more", word);
      v.kind = ref.prefix == 'c' ? COMPUTE : ref.prefix == 'f' ? FIX : VARIABLE;
      v.index = ref.index;
      if (v.kind == VARIABLE && v.index > 0)
        error->all(FLERR, "Fix print/csv: value {}: a variable must be equal-style, without "
                          "an index", word);
      v.id = ref.id;
    } else {
      error->all(FLERR, "Fix print/csv: value {} is not one of {}", word, VALUES_ALLOWED);
    }
    values.push_back(v);
  }
  if (values.empty()) error->all(FLERR, "Fix print/csv: no values to print ({})", VALUES_ALLOWED);
  if (file.empty()) error->all(FLERR, "Fix print/csv needs the keyword file FILE");

  if (comm->me == 0) {
    fp = fopen(file.c_str(), "w");
    if (!fp)
      error->one(FLERR, "Fix print/csv: cannot open file {}: {}", file, strerror(errno));
    if (has_title) {
      buffer = title;
      buffer += '\n';
    }
  }
}

/* ---------------------------------------------------------------------- */

FixPrintCSV::~FixPrintCSV()
{
  // no error can be raised here: what is left goes out as far as it can
  if (fp) {
    if (!buffer.empty()) fwrite(buffer.data(), 1, buffer.size(), fp);
    fclose(fp);
  }
}

/* ---------------------------------------------------------------------- */

int FixPrintCSV::setmask()
{
  return END_OF_STEP;
}

/* ----------------------------------------------------------------------
   look the computes, fixes and variables up again (they may have been
   redefined since the fix was) and check that each gives a global value
------------------------------------------------------------------------- */

void FixPrintCSV::init()
{
  for (auto &v : values) {
    if (v.kind == COMPUTE) {
      v.compute = modify->get_compute_by_id(v.id);
      if (!v.compute) error->all(FLERR, "Fix print/csv: no compute with ID {} ({})", v.id, v.name);
      if (v.index == 0 && !v.compute->scalar_flag)
        error->all(FLERR, "Fix print/csv: compute {} has no global scalar ({})", v.id, v.name);
      if (v.index > 0 && !v.compute->vector_flag)
        error->all(FLERR, "Fix print/csv: compute {} has no global vector ({})", v.id, v.name);
      if (v.index > 0 && !v.compute->size_vector_variable && v.index > v.compute->size_vector)
        error->all(FLERR, "Fix print/csv: {} is beyond the {} elements of compute {}'s vector",
                   v.name, v.compute->size_vector, v.id);
    } else if (v.kind == FIX) {
      v.fix = modify->get_fix_by_id(v.id);
      if (!v.fix) error->all(FLERR, "Fix print/csv: no fix with ID {} ({})", v.id, v.name);
      if (v.index == 0 && !v.fix->scalar_flag)
        error->all(FLERR, "Fix print/csv: fix {} has no global scalar ({})", v.id, v.name);
      if (v.index > 0 && !v.fix->vector_flag)
        error->all(FLERR, "Fix print/csv: fix {} has no global vector ({})", v.id, v.name);
      if (v.index > 0 && !v.fix->size_vector_variable && v.index > v.fix->size_vector)
        error->all(FLERR, "Fix print/csv: {} is beyond the {} elements of fix {}'s vector",
                   v.name, v.fix->size_vector, v.id);
      if (v.fix->global_freq > 0 && nevery % v.fix->global_freq)
        error->all(FLERR, "Fix print/csv: fix {} gives its values every {} steps, not at every "
                          "{} steps ({})", v.id, v.fix->global_freq, nevery, v.name);
    } else if (v.kind == VARIABLE) {
      v.ivar = input->variable->find(v.id.c_str());
      if (v.ivar < 0) error->all(FLERR, "Fix print/csv: no variable {} ({})", v.id, v.name);
      if (!input->variable->equalstyle(v.ivar))
        error->all(FLERR, "Fix print/csv: variable {} is not equal-style ({})", v.id, v.name);
    }
  }
  // the computes (pe above all) must know that they are wanted at the next row
  const bigint step = update->ntimestep;
  const bigint next = step % nevery == 0 && step != last_row ? step : (step / nevery + 1) * nevery;
  modify->addstep_compute_all(next);
}

/* ----------------------------------------------------------------------
   a row at the start of a run if the step is one of the fix's and its row
   is not written yet (a run continued by run N upto writes none twice)
------------------------------------------------------------------------- */

void FixPrintCSV::setup(int)
{
  end_of_step();
}

/* ---------------------------------------------------------------------- */

void FixPrintCSV::end_of_step()
{
  const bigint step = update->ntimestep;
  if (step % nevery || step == last_row) return;
  modify->clearstep_compute();
  write_row();
  last_row = step;
  modify->addstep_compute(step + nevery);
}

/* ---------------------------------------------------------------------- */

void FixPrintCSV::post_run()
{
  flush();
}

/* ----------------------------------------------------------------------
   every rank evaluates (computes and variables sum over ranks), rank 0
   writes
------------------------------------------------------------------------- */

void FixPrintCSV::write_row()
{
  const bool writer = comm->me == 0;
  bool first = true;
  for (auto &v : values) {
    double x = 0.0;
    bool integer = false;
    switch (v.kind) {
      case STEP:
        integer = true;
        break;
      case TIME:
        x = update->atime + (double) (update->ntimestep - update->atimestep) * update->dt;
        break;
      case DT:
        x = update->dt;
        break;
      case COMPUTE: {
        Compute *c = v.compute;
        if (v.index == 0) {
          if (!(c->invoked_flag & Compute::INVOKED_SCALAR)) {
            c->compute_scalar();
            c->invoked_flag |= Compute::INVOKED_SCALAR;
          }
          x = c->scalar;
        } else {
          if (!(c->invoked_flag & Compute::INVOKED_VECTOR)) {
            c->compute_vector();
            c->invoked_flag |= Compute::INVOKED_VECTOR;
          }
          if (v.index > c->size_vector)
            error->all(FLERR, "Fix print/csv: {} is beyond the {} elements of compute {}'s "
                              "vector", v.name, c->size_vector, v.id);
          x = c->vector[v.index - 1];
        }
        break;
      }
      case FIX:
        if (v.index > 0 && v.index > v.fix->size_vector)
          error->all(FLERR, "Fix print/csv: {} is beyond the {} elements of fix {}'s vector",
                     v.name, v.fix->size_vector, v.id);
        x = v.index == 0 ? v.fix->compute_scalar() : v.fix->compute_vector(v.index - 1);
        break;
      case VARIABLE:
        x = input->variable->compute_equal(v.ivar);
        break;
    }
    if (!writer) continue;
    if (!first) buffer += ',';
    first = false;
    if (integer)
      append_integer(buffer, update->ntimestep);
    else
      append_shortest(buffer, x);
  }
  if (!writer) return;
  buffer += '\n';
  if (buffer.size() >= FLUSH_BYTES) flush();
}

/* ---------------------------------------------------------------------- */

void FixPrintCSV::flush()
{
  if (!fp || buffer.empty()) return;
  if (fwrite(buffer.data(), 1, buffer.size(), fp) != buffer.size())
    error->one(FLERR, "Fix print/csv: writing the file failed: {}", strerror(errno));
  fflush(fp);
  buffer.clear();
}
