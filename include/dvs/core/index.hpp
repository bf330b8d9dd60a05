#pragma once
/// \file
/// The one signed index type of dvs. Signed so that differences and reverse loops are safe;
/// pointer-sized so that a batch of 64 grids of 32^3 x 64 channels never overflows.
#include <cstddef>

namespace dvs {
using index_t = std::ptrdiff_t;
}  // namespace dvs
