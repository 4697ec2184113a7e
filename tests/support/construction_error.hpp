#pragma once
/// @file
/// Test support: the message of the std::invalid_argument a block's constructor throws.

#include <stdexcept>
#include <string>

namespace pdr::test {

/// what() of the std::invalid_argument that `Block(params)` throws, or "no exception".
template <class Block, class Params>
std::string construction_error(const Params& params) {
  try {
    Block block(params);
    (void)block;
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "no exception";
}

}  // namespace pdr::test
