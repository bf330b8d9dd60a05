// libFuzzer entry points for the in-memory readers. One source, one reader per build:
// DVS_FUZZ_PLY, DVS_FUZZ_LAS, DVS_FUZZ_CSV or DVS_FUZZ_NPY picks it (see fuzz/run.sh).
// dvs::error is the expected outcome of bad input; anything else (a crash, a sanitizer report,
// another exception, a timeout or an out-of-memory) is a finding.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "dvs/io/csv.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/npy.hpp"
#include "dvs/io/ply.hpp"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  const std::span<const std::byte> bytes(reinterpret_cast<const std::byte*>(data), size);
  try {
#if defined(DVS_FUZZ_PLY)
    const auto cloud = dvs::parse_ply(bytes, "fuzz.ply");
    cloud.check_consistent("fuzz");
#elif defined(DVS_FUZZ_LAS)
    const auto cloud = dvs::parse_las(bytes, "fuzz.las");
    cloud.check_consistent("fuzz");
#elif defined(DVS_FUZZ_CSV)
    // The first byte picks the options, so the spec and delimiter paths are fuzzed as well.
    dvs::CsvOptions options;
    std::string_view text(reinterpret_cast<const char*>(data), size);
    if (!text.empty()) {
      const unsigned char mode = static_cast<unsigned char>(text.front());
      if (mode % 4 == 1) options.columns = "x,y,z,label,skip";
      if (mode % 4 == 2) options.columns = "z=2,x=0,y=1,class=4";
      if (mode / 4 % 4 == 1) options.delimiter = ',';
      if (mode / 4 % 4 == 2) options.delimiter = ' ';
      if (mode / 16 % 2 == 1) options.label_field = "label";
    }
    const auto cloud = dvs::parse_csv(text, "fuzz.csv", options);
    cloud.check_consistent("fuzz");
#elif defined(DVS_FUZZ_NPY)
    const auto array = dvs::parse_npy(bytes, "fuzz.npy");
    (void)array.to_float();
#else
#error "define one of DVS_FUZZ_PLY, DVS_FUZZ_LAS, DVS_FUZZ_CSV, DVS_FUZZ_NPY"
#endif
  } catch (const dvs::error&) {
  }
  return 0;
}
