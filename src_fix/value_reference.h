/* -*- c++ -*- ----------------------------------------------------------
   A reference to a value of a compute, fix or variable as LAMMPS's output
   commands take it: c_ID, c_ID[I], f_ID, f_ID[I], v_name (fix print/csv's
   values, fix snapshots/text's columns). The wheel ships no arg_info.h, so
   both fixes parse it here.
------------------------------------------------------------------------- */

#ifndef LMP_RAREFIED_VALUE_REFERENCE_H
#define LMP_RAREFIED_VALUE_REFERENCE_H

#include "utils.h"

#include <string>

namespace LAMMPS_NS {

struct ValueReference {
  char prefix = 0;    // 'c', 'f' or 'v'
  std::string id;     // the compute's, fix's or variable's name
  int index = 0;      // 0: no index, I >= 1: element or column I
};

// NONE: not of the form X_..., BAD_FORM: a bracket that is not [I] at the end,
// BAD_INDEX: [I] with I not an integer of 1 or more
enum class ReferenceParse { OK, NONE, BAD_FORM, BAD_INDEX };

inline ReferenceParse parse_reference(const std::string &word, ValueReference &ref)
{
  if (word.size() <= 2 || word[1] != '_' || (word[0] != 'c' && word[0] != 'f' && word[0] != 'v'))
    return ReferenceParse::NONE;
  ref.prefix = word[0];
  std::string rest = word.substr(2);
  ref.index = 0;
  const auto open = rest.find('[');
  if (open != std::string::npos) {
    if (rest.back() != ']' || open == 0 || open + 2 >= rest.size()) return ReferenceParse::BAD_FORM;
    const std::string index = rest.substr(open + 1, rest.size() - open - 2);
    if (!utils::is_integer(index) || std::stoi(index) < 1) return ReferenceParse::BAD_INDEX;
    ref.index = std::stoi(index);
    rest = rest.substr(0, open);
  }
  ref.id = rest;
  return ReferenceParse::OK;
}

}    // namespace LAMMPS_NS

#endif
