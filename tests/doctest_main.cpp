// The runner of every doctest program: doctest's own, with one change: a run in which a test
// case skipped (support/skip.hpp) and nothing failed exits with skip_exit_code, which ctest
// reports as "Skipped".
#define DOCTEST_CONFIG_IMPLEMENT
#include <doctest/doctest.h>

#include "support/skip.hpp"

int main(int argc, char** argv) {
  doctest::Context context(argc, argv);
  const int status = context.run();
  if (context.shouldExit() || status != 0) return status;
  return dvs::test::skip_record().skipped > 0 ? dvs::test::skip_exit_code : 0;
}
