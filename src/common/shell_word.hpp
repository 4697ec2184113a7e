#pragma once
/// @file
/// shell_word: a string as one word of a POSIX shell command line — as it is when it needs no
/// quoting, else in single quotes (a quote inside as '\''). For the commands pdr prints for people
/// to paste (pdrd's offline pdr-identify command) and the ones it hands to /bin/sh (gnuplot).

#include <algorithm>
#include <cctype>
#include <string>
#include <string_view>

namespace pdr {

inline std::string shell_word(std::string_view w) {
  const bool plain = !w.empty() && std::all_of(w.begin(), w.end(), [](char c) {
    return std::isalnum(static_cast<unsigned char>(c)) != 0 || std::string_view("_-./=:,+@%").find(c) != std::string_view::npos;
  });
  if (plain) return std::string(w);
  std::string q = "'";
  for (const char c : w) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

}  // namespace pdr
