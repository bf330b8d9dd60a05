// The tiny models' passes, compiled once for the test files that share them (tiny_models.hpp).
#include "tiny_models.hpp"

namespace dvs {
template struct ArchitecturePasses<test::TinyMS2>;
template struct ArchitecturePasses<test::TinyMS1>;
template struct ArchitecturePasses<test::TinyVoxNet>;
}  // namespace dvs
