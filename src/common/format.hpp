#pragma once
/// @file
/// The one number format of pdr's messages (errors, reports, design summaries): printf's `%.6g`,
/// the same text as an ostream at precision 6, so "0.3103", "1e+308", "inf", "nan". Non-RT (it
/// allocates a std::string).

#include <cstdio>
#include <string>

namespace pdr {

/// `v` as `%.6g`. Non-RT.
inline std::string format_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace pdr
