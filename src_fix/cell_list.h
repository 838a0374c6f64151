/* -*- c++ -*- ----------------------------------------------------------
   A cell list over the first n atoms (local and ghost) at their current
   positions, rebuilt whenever asked: pair harmonic/stochastic finds the pairs
   inside the vicinity with it each step under fix nve/subcycle (instead of a
   neighbor list, whose skin would make it rebuild every few large steps and
   walk the pairs out to the skin every step), and fix nve/subcycle its
   search ahead.
   Cells are at least `size` wide and at most about 2 per atom per dimension,
   over the atoms' bounding box. The atoms are sorted by cell (ascending index
   within a cell) with copies of their coordinates, so that the pair loop
   reads memory in order.
------------------------------------------------------------------------- */

#ifndef LMP_RAREFIED_CELL_LIST_H
#define LMP_RAREFIED_CELL_LIST_H

#include <algorithm>
#include <cmath>
#include <vector>

namespace LAMMPS_NS {

class CellList {
 public:
  void build(double *const *x, int n, int ndim, double size)
  {
    // LAMMPS keeps x contiguous: x[0] as one array
    build(n > 0 ? x[0] : nullptr, n, ndim, size);
  }

  // the same over positions stored as one array of 3 n coordinates
  void build(const double *xx, int n, int ndim, double size)
  {
    ndim_ = ndim;
    n_ = n;
    // the bounding box
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    for (int i = 0; i < n; i++)
      for (int d = 0; d < 3; d++) {
        const double c = xx[3 * i + d];
        lo[d] = c < lo[d] ? c : lo[d];
        hi[d] = c > hi[d] ? c : hi[d];
      }
    for (int d = 0; d < 3; d++) {
      lo_[d] = d < ndim ? lo[d] : INFINITY;
      hi_[d] = d < ndim ? hi[d] : -INFINITY;
    }
    const int count = std::max(n, 1);
    // a little over `size`, so that round-off in the cell index cannot part
    // two atoms closer than size by two cells
    size_ = std::max(size * (1.0 + 1e-12), 1e-300);
    const double limit = ndim == 2 ? 2.0 * std::sqrt((double) count) : 2.0 * std::cbrt((double) count);
    for (int d = 0; d < ndim; d++) size_ = std::max(size_, (hi_[d] - lo_[d]) / limit);
    for (int d = 0; d < 3; d++)
      ncell_[d] = d < ndim ? std::max(1, (int) ((hi_[d] - lo_[d]) / size_) + 1) : 1;
    const std::size_t ncells = (std::size_t) ncell_[0] * ncell_[1] * ncell_[2];
    // counting sort by cell, stable: ascending index within a cell
    start_.assign(ncells + 1, 0);
    cell_.resize(count);
    coord_.resize(3 * (std::size_t) count);
    const double inverse = 1.0 / size_;
    for (int i = 0; i < n; i++) {
      int c[3] = {0, 0, 0};
      for (int d = 0; d < ndim; d++)
        c[d] = std::min((int) ((xx[3 * (std::size_t) i + d] - lo_[d]) * inverse), ncell_[d] - 1);
      cell_[i] = (c[2] * ncell_[1] + c[1]) * ncell_[0] + c[0];
      for (int d = 0; d < 3; d++) coord_[3 * (std::size_t) i + d] = c[d];
      start_[cell_[i] + 1]++;
    }
    for (std::size_t c = 0; c < ncells; c++) start_[c + 1] += start_[c];
    order_.resize(count);
    xs_.resize(3 * (std::size_t) count);
    fill_ = start_;
    place_.resize(count);
    for (int i = 0; i < n; i++) {
      const int e = fill_[cell_[i]]++;
      order_[e] = i;
      place_[i] = e;
      for (int d = 0; d < 3; d++) xs_[3 * (std::size_t) e + d] = xx[3 * (std::size_t) i + d];
    }
  }

  double cell_size() const { return size_; }
  // atom i's coordinates as the build copied them
  const double *xi_of(int i) const { return &xs_[3 * (std::size_t) place_[i]]; }

  // take(j) for every atom j != i of the cells within `span` of atom i's cell
  // (every atom closer than span to atom i, and more)
  template <class Take> void visit(int i, double span, Take &&take) const
  {
    const int *c = &coord_[3 * (std::size_t) i];
    const int k = std::max(1, (int) std::ceil(span / size_));
    int lo3[3], hi3[3];
    for (int d = 0; d < 3; d++) {
      lo3[d] = std::max(0, c[d] - (d < ndim_ ? k : 0));
      hi3[d] = std::min(ncell_[d] - 1, c[d] + (d < ndim_ ? k : 0));
    }
    for (int cz = lo3[2]; cz <= hi3[2]; cz++)
      for (int cy = lo3[1]; cy <= hi3[1]; cy++)
        for (int cx = lo3[0]; cx <= hi3[0]; cx++) {
          const int id = (cz * ncell_[1] + cy) * ncell_[0] + cx;
          for (int e = start_[id]; e < start_[id + 1]; e++)
            if (order_[e] != i) take(order_[e]);
        }
  }

  // take(j, rsq) for every atom j != i closer than `span` to atom i (rsq
  // their squared distance, from the positions of the build). Only the cells
  // the disk (ball) of radius span around the atom reaches are looked into:
  // per row, the run of cells its chord spans
  template <class Take> void visit_within(int i, double span, Take &&take) const
  {
    const double spansq = span * span;
    const double *xs = xs_.data();
    const double *xi = xi_of(i);
    // a margin for round-off in the cell indices of the build
    const double wide = span * (1.0 + 1e-9) + 1e-9 * size_;
    const double inverse = 1.0 / size_;
    auto cell_of = [&](int d, double c) {
      const double f = (c - lo_[d]) * inverse;
      if (!(f > 0.0)) return 0;
      return std::min((int) f, ncell_[d] - 1);
    };
    // distance from coordinate c to cell k's slab along d (0 inside)
    auto gap = [&](int d, int k, double c) {
      const double a = lo_[d] + k * size_, b = a + size_;
      return std::max(0.0, std::max(a - c, c - b) - 1e-9 * size_);
    };
    int lo3[3] = {0, 0, 0}, hi3[3] = {0, 0, 0};
    for (int d = 1; d < ndim_; d++) {
      lo3[d] = cell_of(d, xi[d] - wide);
      hi3[d] = cell_of(d, xi[d] + wide);
    }
    for (int cz = lo3[2]; cz <= hi3[2]; cz++) {
      const double gz = ndim_ == 3 ? gap(2, cz, xi[2]) : 0.0;
      for (int cy = lo3[1]; cy <= hi3[1]; cy++) {
        const double gy = gap(1, cy, xi[1]);
        const double rem = wide * wide - gy * gy - gz * gz;
        if (rem < 0.0) continue;
        const double half = std::sqrt(rem);
        const int row = (cz * ncell_[1] + cy) * ncell_[0];
        const int end = start_[row + cell_of(0, xi[0] + half) + 1];
        for (int e = start_[row + cell_of(0, xi[0] - half)]; e < end; e++) {
          const double dx = xi[0] - xs[3 * e], dy = xi[1] - xs[3 * e + 1], dz = xi[2] - xs[3 * e + 2];
          const double rsq = dx * dx + dy * dy + dz * dz;
          if (rsq < spansq && order_[e] != i) take(order_[e], rsq);
        }
      }
    }
  }

  // take(a, b, rsq) once for every pair of atoms closer than `span`, which
  // must not exceed the cell size; a < b. The cells of a row are contiguous in
  // the sorted order, so each atom looks at one range in its own row (its
  // cell's later atoms and the next cell's) and one range of three cells in
  // each row of the half stencil after it
  template <class Take> void pairs(double span, Take &&take) const
  {
    const double spansq = span * span;
    int rows[5][2], nrows = 0;    // (dy, dz) of the rows after an atom's own
    rows[nrows][0] = 1, rows[nrows][1] = 0, nrows++;
    if (ndim_ == 3)
      for (int dy = -1; dy <= 1; dy++) rows[nrows][0] = dy, rows[nrows][1] = 1, nrows++;
    const double *xs = xs_.data();
    const int nx = ncell_[0], ny = ncell_[1], nz = ncell_[2];
    for (int ea = 0; ea < n_; ea++) {
      const int a = order_[ea];
      const int id = cell_[a];
      const int *c = &coord_[3 * (std::size_t) a];
      const int cx = c[0], cy = c[1], cz = c[2];
      const double xa = xs[3 * ea], ya = xs[3 * ea + 1], za = xs[3 * ea + 2];
      auto range = [&](int lo, int hi) {
        for (int eb = lo; eb < hi; eb++) {
          const double dx = xa - xs[3 * eb];
          const double dy = ya - xs[3 * eb + 1];
          const double dz = za - xs[3 * eb + 2];
          const double rsq = dx * dx + dy * dy + dz * dz;
          if (rsq < spansq) {
            const int b = order_[eb];
            a < b ? take(a, b, rsq) : take(b, a, rsq);
          }
        }
      };
      const int xlo = cx > 0 ? cx - 1 : 0, xhi = cx + 1 < nx ? cx + 1 : nx - 1;
      range(ea + 1, start_[id - cx + xhi + 1]);
      for (int r = 0; r < nrows; r++) {
        const int y = cy + rows[r][0], z = cz + rows[r][1];
        if (y < 0 || y >= ny || z >= nz) continue;
        const int row = (z * ny + y) * nx;
        range(start_[row + xlo], start_[row + xhi + 1]);
      }
    }
  }

  double memory_usage() const
  {
    return (double) (start_.capacity() + fill_.capacity() + cell_.capacity() +
                     coord_.capacity() + order_.capacity() + place_.capacity()) * sizeof(int) + (double) xs_.capacity() * sizeof(double);
  }

 private:
  int ndim_ = 3, n_ = 0;
  double lo_[3] = {0.0, 0.0, 0.0}, hi_[3] = {0.0, 0.0, 0.0}, size_ = 1.0;
  int ncell_[3] = {1, 1, 1};
  std::vector<int> start_, fill_, cell_, coord_, order_, place_;
  std::vector<double> xs_;
};

}    // namespace LAMMPS_NS

#endif
