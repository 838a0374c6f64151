/* ----------------------------------------------------------------------
   Fix snapshots/text. See fix_snapshots_text.h and doc/fix_snapshots_text.md.
------------------------------------------------------------------------- */

#include "fix_snapshots_text.h"

#include "shortest_text.h"
#include "value_reference.h"

#include "atom.h"
#include "comm.h"
#include "compute.h"
#include "domain.h"
#include "error.h"
#include "group.h"
#include "input.h"
#include "modify.h"
#include "update.h"
#include "utils.h"
#include "variable.h"

#include <algorithm>
#include <cerrno>
#include <cstdio>
#include <cstring>
#include <numeric>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

const char *const COLUMNS_ALLOWED =
    "id, type, x, y, z, vx, vy, vz, c_ID, c_ID[I], f_ID, f_ID[I] or v_name (per-atom)";

}    // namespace

/* ----------------------------------------------------------------------
   fix ID group snapshots/text N file FILE column ... [first S] [last L]
------------------------------------------------------------------------- */

FixSnapshotsText::FixSnapshotsText(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), period(1), first(0), last(-1), last_written(-1), fp(nullptr)
{
  const char *usage = "fix ID group snapshots/text N file FILE column ... [first S] [last L]";
  if (narg < 7 || strcmp(arg[4], "file") != 0)
    error->all(FLERR, "Fix snapshots/text needs: {}", usage);
  const int every = utils::inumeric(FLERR, arg[3], false, lmp);
  if (every <= 0)
    error->all(FLERR, "Fix snapshots/text: N = {} must be a positive number of steps", arg[3]);
  const std::string file = arg[5];

  static const char *const names[8] = {"id", "type", "x", "y", "z", "vx", "vy", "vz"};
  bool last_given = false;
  for (int iarg = 6; iarg < narg; iarg++) {
    const std::string word = arg[iarg];
    if (word == "first" || word == "last") {
      if (iarg + 1 >= narg)
        error->all(FLERR, "Fix snapshots/text: keyword {} needs a step", word);
      const bigint s = utils::bnumeric(FLERR, arg[++iarg], false, lmp);
      if (s < 0) error->all(FLERR, "Fix snapshots/text: {} {} must be a step >= 0", word, s);
      if (word == "first")
        first = s;
      else
        last = s, last_given = true;
      continue;
    }
    Column c{ID, word, "", 0, nullptr, nullptr, -1};
    ValueReference ref;
    const ReferenceParse parsed = parse_reference(word, ref);
    int known = -1;
    for (int n = 0; n < 8; n++)
      if (word == names[n]) known = n;
    if (known >= 0) {
      c.kind = known;
    } else if (parsed != ReferenceParse::NONE) {
      if (parsed == ReferenceParse::BAD_FORM)
        error->all(FLERR, "Fix snapshots/text: column {} is not one of {}", word, COLUMNS_ALLOWED);
      if (parsed == ReferenceParse::BAD_INDEX)
        error->all(FLERR, "Fix snapshots/text: index in {} must be an integer of 1 or more", word);
      c.kind = ref.prefix == 'c' ? COMPUTE : ref.prefix == 'f' ? FIX : VARIABLE;
      c.index = ref.index;
      if (c.kind == VARIABLE && c.index > 0)
        error->all(FLERR, "Fix snapshots/text: column {}: a variable must be atom-style, "
                          "without an index", word);
      c.id = ref.id;
    } else {
      error->all(FLERR, "Fix snapshots/text: column {} is not one of {}", word, COLUMNS_ALLOWED);
    }
    if (!header_columns.empty()) header_columns += ' ';
    header_columns += word;
    columns.push_back(c);
  }
  if (columns.empty())
    error->all(FLERR, "Fix snapshots/text: no columns ({}): {}", COLUMNS_ALLOWED, usage);
  if (last_given && last < first)
    error->all(FLERR, "Fix snapshots/text: last {} is before first {}", last, first);
  if (domain->triclinic)
    error->all(FLERR, "Fix snapshots/text supports orthogonal boxes only");

  // end_of_step() is called every nevery steps: every N if the schedule
  // (first, first + N, ...) falls on multiples of N, else every step
  nevery = first % every == 0 ? every : 1;
  period = every;

  if (comm->me == 0) {
    fp = fopen(file.c_str(), "w");
    if (!fp)
      error->one(FLERR, "Fix snapshots/text: cannot open file {}: {}", file, strerror(errno));
  }
}

/* ---------------------------------------------------------------------- */

FixSnapshotsText::~FixSnapshotsText()
{
  if (fp) fclose(fp);
}

/* ---------------------------------------------------------------------- */

int FixSnapshotsText::setmask()
{
  return END_OF_STEP;
}

/* ---------------------------------------------------------------------- */

void FixSnapshotsText::init()
{
  for (auto &c : columns) {
    if (c.kind == COMPUTE) {
      c.compute = modify->get_compute_by_id(c.id);
      if (!c.compute)
        error->all(FLERR, "Fix snapshots/text: no compute with ID {} ({})", c.id, c.name);
      if (!c.compute->peratom_flag)
        error->all(FLERR, "Fix snapshots/text: compute {} has no per-atom values ({})", c.id,
                   c.name);
      if ((c.index == 0) != (c.compute->size_peratom_cols == 0) ||
          c.index > c.compute->size_peratom_cols)
        error->all(FLERR, "Fix snapshots/text: {} does not match compute {}'s per-atom {} ",
                   c.name, c.id, c.compute->size_peratom_cols ? "array" : "vector");
    } else if (c.kind == FIX) {
      c.fix = modify->get_fix_by_id(c.id);
      if (!c.fix) error->all(FLERR, "Fix snapshots/text: no fix with ID {} ({})", c.id, c.name);
      if (!c.fix->peratom_flag)
        error->all(FLERR, "Fix snapshots/text: fix {} has no per-atom values ({})", c.id,
                   c.name);
      if ((c.index == 0) != (c.fix->size_peratom_cols == 0) ||
          c.index > c.fix->size_peratom_cols)
        error->all(FLERR, "Fix snapshots/text: {} does not match fix {}'s per-atom {}", c.name,
                   c.id, c.fix->size_peratom_cols ? "array" : "vector");
      if (c.fix->peratom_freq > 0 && period % c.fix->peratom_freq)
        error->all(FLERR, "Fix snapshots/text: fix {} gives its per-atom values every {} "
                          "steps, not at every {} steps ({})", c.id, c.fix->peratom_freq,
                   period, c.name);
    } else if (c.kind == VARIABLE) {
      c.ivar = input->variable->find(c.id.c_str());
      if (c.ivar < 0) error->all(FLERR, "Fix snapshots/text: no variable {} ({})", c.id, c.name);
      if (!input->variable->atomstyle(c.ivar))
        error->all(FLERR, "Fix snapshots/text: variable {} is not atom-style ({})", c.id,
                   c.name);
    }
  }
  // the per-atom computes must know that they are wanted at the next snapshot
  bigint next = std::max(update->ntimestep, first);
  if (next > first) next = first + (next - first + period - 1) / period * period;
  if (next == last_written) next += period;
  modify->addstep_compute_all(next);
}

/* ---------------------------------------------------------------------- */

bool FixSnapshotsText::on_schedule(bigint step) const
{
  return step >= first && (last < 0 || step <= last) && (step - first) % period == 0 &&
      step != last_written;
}

/* ----------------------------------------------------------------------
   a snapshot at the start of a run if the step is one of the schedule's and
   its snapshot is not written yet (run N upto writes none twice)
------------------------------------------------------------------------- */

void FixSnapshotsText::setup(int)
{
  end_of_step();
}

/* ---------------------------------------------------------------------- */

void FixSnapshotsText::end_of_step()
{
  const bigint step = update->ntimestep;
  if (!on_schedule(step)) return;
  modify->clearstep_compute();
  write_snapshot();
  last_written = step;
  if (last < 0 || step + period <= last) modify->addstep_compute(step + period);
}

/* ---------------------------------------------------------------------- */

void FixSnapshotsText::post_run()
{
  if (fp) fflush(fp);
}

/* ----------------------------------------------------------------------
   pack id and the columns of the group's atoms on every rank, gather them
   on rank 0, sort by id and write one snapshot in one piece
------------------------------------------------------------------------- */

void FixSnapshotsText::write_snapshot()
{
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const int ncol = (int) columns.size();
  const int stride = ncol + 1;    // the id first, for the sort

  // per-atom values that need evaluating: invoke the computes, the variables
  std::vector<const double *> vectors(ncol, nullptr);
  std::vector<double **> arrays(ncol, nullptr);
  scratch.resize((std::size_t) ncol * std::max(nlocal, 1));
  for (int k = 0; k < ncol; k++) {
    auto &c = columns[k];
    if (c.kind == COMPUTE) {
      if (!(c.compute->invoked_flag & Compute::INVOKED_PERATOM)) {
        c.compute->compute_peratom();
        c.compute->invoked_flag |= Compute::INVOKED_PERATOM;
      }
      if (c.index == 0)
        vectors[k] = c.compute->vector_atom;
      else
        arrays[k] = c.compute->array_atom;
    } else if (c.kind == FIX) {
      if (c.index == 0)
        vectors[k] = c.fix->vector_atom;
      else
        arrays[k] = c.fix->array_atom;
    } else if (c.kind == VARIABLE) {
      double *out = &scratch[(std::size_t) k * std::max(nlocal, 1)];
      input->variable->compute_atom(c.ivar, igroup, out, 1, 0);
      vectors[k] = out;
    }
  }

  int n = 0;
  for (int i = 0; i < nlocal; i++)
    if (mask[i] & groupbit) n++;
  pack.resize((std::size_t) stride * std::max(n, 1));
  double **x = atom->x;
  double **v = atom->v;
  int m = 0;
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    double *row = &pack[(std::size_t) stride * m++];
    row[0] = (double) atom->tag[i];
    for (int k = 0; k < ncol; k++) {
      const auto &c = columns[k];
      double value = 0.0;
      switch (c.kind) {
        case ID: value = (double) atom->tag[i]; break;
        case TYPE: value = (double) atom->type[i]; break;
        case X: value = x[i][0]; break;
        case Y: value = x[i][1]; break;
        case Z: value = x[i][2]; break;
        case VX: value = v[i][0]; break;
        case VY: value = v[i][1]; break;
        case VZ: value = v[i][2]; break;
        default:
          value = vectors[k] ? vectors[k][i] : arrays[k][i][c.index - 1];
      }
      row[k + 1] = value;
    }
  }

  // gather on rank 0 (counts in doubles)
  const int nprocs = comm->nprocs;
  const int mine = n * stride;
  if (comm->me == 0) counts.resize(nprocs), displs.resize(nprocs);
  MPI_Gather(&mine, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world);
  int total = 0;
  if (comm->me == 0) {
    for (int p = 0; p < nprocs; p++) displs[p] = total, total += counts[p];
    all.resize(std::max(total, 1));
  }
  MPI_Gatherv(pack.data(), mine, MPI_DOUBLE, all.data(), counts.data(), displs.data(),
              MPI_DOUBLE, 0, world);
  if (comm->me != 0) return;

  const int natoms = total / stride;
  order.resize(natoms);
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](int a, int b) {
    return all[(std::size_t) stride * a] < all[(std::size_t) stride * b];
  });

  // the header of dump custom with dump_modify time yes
  const double time = update->atime + (double) (update->ntimestep - update->atimestep) * update->dt;
  text.clear();
  text += "ITEM: TIME\n";
  append_shortest(text, time);
  text += "\nITEM: TIMESTEP\n";
  append_integer(text, update->ntimestep);
  text += "\nITEM: NUMBER OF ATOMS\n";
  append_integer(text, natoms);
  text += "\nITEM: BOX BOUNDS";
  static const char letters[4] = {'p', 'f', 's', 'm'};
  for (int d = 0; d < 3; d++) {
    text += ' ';
    text += letters[domain->boundary[d][0]];
    text += letters[domain->boundary[d][1]];
  }
  text += '\n';
  for (int d = 0; d < 3; d++) {
    char line[64];
    snprintf(line, sizeof(line), "%-1.16e %-1.16e\n", domain->boxlo[d], domain->boxhi[d]);
    text += line;
  }
  text += "ITEM: ATOMS ";
  text += header_columns;
  text += '\n';
  for (int a : order) {
    const double *row = &all[(std::size_t) stride * a];
    for (int k = 0; k < ncol; k++) {
      if (k) text += ' ';
      const int kind = columns[k].kind;
      if (kind == ID || kind == TYPE)
        append_integer(text, (int64_t) row[k + 1]);
      else
        append_shortest(text, row[k + 1]);
    }
    text += '\n';
  }
  if (fwrite(text.data(), 1, text.size(), fp) != text.size())
    error->one(FLERR, "Fix snapshots/text: writing the file failed: {}", strerror(errno));
}
