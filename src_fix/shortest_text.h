/* -*- c++ -*- ----------------------------------------------------------
   Numbers as text for fix print/csv and fix snapshots/text: a double as the
   shortest decimal that reads back as the same double (std::to_chars), an
   integer as its digits. The shortest form gives the same doubles back as
   printf's %.17g (a reader parses both to the same value), at about a
   seventh of the cost, which made most of the output time of a run of fix
   nve/subcycle (doc/output_format.md).
------------------------------------------------------------------------- */

#ifndef LMP_RAREFIED_SHORTEST_TEXT_H
#define LMP_RAREFIED_SHORTEST_TEXT_H

#include <charconv>
#include <cmath>
#include <cstdint>
#include <string>

namespace LAMMPS_NS {

// append x to out: the shortest decimal that reads back as x (-0 as -0, as
// %.17g writes it); inf and nan as printf writes them
inline void append_shortest(std::string &out, double x)
{
  char buf[32];
  if (std::isnan(x)) {
    out += "nan";
    return;
  }
  if (std::isinf(x)) {
    out += x > 0 ? "inf" : "-inf";
    return;
  }
  const auto res = std::to_chars(buf, buf + sizeof(buf), x);
  out.append(buf, res.ptr);
}

inline void append_integer(std::string &out, int64_t n)
{
  char buf[24];
  const auto res = std::to_chars(buf, buf + sizeof(buf), n);
  out.append(buf, res.ptr);
}

}    // namespace LAMMPS_NS

#endif
