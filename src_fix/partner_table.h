/* -*- c++ -*- ----------------------------------------------------------
   The interacting partners of each atom for fix nve/subcycle: how many, their
   IDs and their indices, MAX slots per atom. Pair harmonic/stochastic fills
   the rows of the local atoms in its pass over the pairs inside the vicinity,
   which meets every interacting encounter at the step end (and knows both
   atoms' indices); the fix reads them at the next step's start, where nothing
   has renumbered the atoms since, and fills the ghosts' rows by forward
   communication. Without a fresh pass (step) it copies them from the
   encounter lists and looks the indices up by ID.
------------------------------------------------------------------------- */

#ifndef LMP_RAREFIED_PARTNER_TABLE_H
#define LMP_RAREFIED_PARTNER_TABLE_H

#include "lmptype.h"

#include <vector>

namespace LAMMPS_NS {

struct PartnerTable {
  // interacting encounters one atom may have at once (sizes the ghost exchange)
  static constexpr int MAX = 16;
  bigint step = -1;    // the step of the pair pass that filled the local rows
  int nlocal = 0;      // the local atoms then
  std::vector<int> count;      // per atom
  std::vector<tagint> tag;     // MAX per atom: the partners' IDs
  std::vector<int> index;      // MAX per atom: their local or ghost indices

  void reserve_atoms(int n)
  {
    if ((int) count.size() < n) {
      count.resize(n);
      tag.resize((std::size_t) n * MAX);
      index.resize((std::size_t) n * MAX);
    }
  }
  // one more partner (ID t, index j) of atom i; beyond MAX only counted (the
  // fix stops on such a count)
  void add(int i, tagint t, int j)
  {
    const int c = count[i]++;
    if (c < MAX) {
      tag[(std::size_t) i * MAX + c] = t;
      index[(std::size_t) i * MAX + c] = j;
    }
  }
};

}    // namespace LAMMPS_NS

#endif
