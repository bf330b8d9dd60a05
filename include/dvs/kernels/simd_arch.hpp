#pragma once
/// \file
/// Which xsimd instruction set a kernel uses for a given channel count (channels are innermost
/// in NDHWC, so kernels vectorise over them).
#include <xsimd/xsimd.hpp>

#include "dvs/core/index.hpp"

namespace dvs::kernels {

using simd_arch = xsimd::default_arch;

namespace detail {
template <class A>
inline constexpr index_t lanes_of = static_cast<index_t>(xsimd::batch<float, A>::size);

// The widest instruction set whose vector width divides the channel count, so small layers
// (4 or 8 channels) still run vectorised on a machine whose widest vectors hold 16 floats.
template <index_t Channels>
constexpr auto pick_arch() {
  if constexpr (Channels % lanes_of<simd_arch> == 0) {
    return simd_arch{};
#if XSIMD_WITH_FMA3_AVX2
  } else if constexpr (Channels % 8 == 0) {
    return xsimd::fma3<xsimd::avx2>{};
#endif
#if XSIMD_WITH_FMA3_SSE
  } else if constexpr (Channels % 4 == 0) {
    return xsimd::fma3<xsimd::sse4_2>{};
#elif XSIMD_WITH_SSE2
  } else if constexpr (Channels % 4 == 0) {
    return xsimd::sse2{};
#endif
  } else {
    return simd_arch{};
  }
}
}  // namespace detail

/// The instruction set the kernels use for a given channel count (see detail::pick_arch).
template <index_t Channels>
using arch_for = decltype(detail::pick_arch<Channels>());

/// True when arch_for<Channels> vectors tile the channels exactly (else kernels take a plain path).
template <index_t Channels>
inline constexpr bool vector_channels = Channels % detail::lanes_of<arch_for<Channels>> == 0;

}  // namespace dvs::kernels
