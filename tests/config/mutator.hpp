#pragma once
/// @file
/// Test support for the bad-config mutation test: one seeded, deterministic mutation of a config's
/// text (and optionally a `--set` override) per case number, with a description to reproduce it.

#include <cstdint>
#include <string>
#include <vector>

namespace pdr::test {

/// One mutated config.
struct Mutant {
  std::string text;                    ///< the mutated YAML (may hold NUL and invalid UTF-8)
  std::vector<std::string> overrides;  ///< `--set` texts to apply as well (mostly none)
  std::string description;             ///< what was done, e.g. "duplicate line 12; tag !!binary on line 3"
};

/// Case `index` of the run with `seed`: 1 to 3 mutations of `text`, chosen and placed by a PRNG seeded
/// from (seed, index), so any case can be made again from those two numbers. The mutations: a number
/// changed (extremes, decades, signs, integers, hex, overflowing literals), a value's type changed
/// (string, list, map, null, bool, empty), a key deleted, a line duplicated (a duplicate map key) or
/// moved, the text or a line cut at a random byte, indentation broken (spaces, tabs), anchors and
/// aliases (undefined, a self-referencing alias, a billion-laughs expansion), merge keys `<<:`, tags
/// (!!str, !!binary, !!int, !!map, !foo, !<...>), a block map turned into a flow one or a flow
/// collection broken, nesting 10,000 levels deep (flow and block), long scalars and keys, NUL bytes,
/// invalid UTF-8, control bytes, a BOM, CRLF, document markers and directives, and `--set` texts with
/// odd paths and values.
Mutant mutate(const std::string& text, std::uint64_t seed, std::uint64_t index);

}  // namespace pdr::test
