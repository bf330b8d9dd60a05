#pragma once
// The message of the dvs::error a call throws, for tests that check what an error says.
#include <string>

#include "dvs/core/error.hpp"

namespace dvs::test {

/// The dvs::error message of f(), or "" when f() returns normally.
template <class F>
std::string error_message(F&& f) {
  try {
    f();
  } catch (const dvs::error& e) {
    return e.what();
  }
  return {};
}

}  // namespace dvs::test
