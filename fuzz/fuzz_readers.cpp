// libFuzzer entry points for every reader of user input, in memory. One source, one reader per
// build: DVS_FUZZ_PLY, _LAS, _CSV, _NPY, _SAFETENSORS (checkpoints), _KITTI (.bin + .label),
// _SEMANTIC3D (.labels), _CLASSMAP (class-map CSV) or _CONFIG (the JSON training config) picks it
// (see fuzz/run.sh).
// dvs::error is the expected outcome of bad input; anything else (a crash, a sanitizer report,
// another exception, a timeout or an out-of-memory) is a finding.
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include <string>

#include "dvs/data/class_map.hpp"
#include "dvs/io/csv.hpp"
#include "dvs/io/kitti.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/npy.hpp"
#include "dvs/io/ply.hpp"
#include "dvs/io/safetensors.hpp"
#include "dvs/io/semantic3d.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/pipeline/train_config.hpp"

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
#elif defined(DVS_FUZZ_SAFETENSORS)
    // What loading a checkpoint reads: the header, every tensor's values, the model description.
    const auto file = dvs::SafetensorsFile::parse_bytes(bytes, "fuzz.safetensors");
    for (const auto& [name, entry] : file.entries()) {
      if (entry.dtype == "F32") (void)file.floats(name);
      if (entry.dtype == "I32") (void)file.int32s(name);
    }
    (void)dvs::read_model_info(file);
#elif defined(DVS_FUZZ_KITTI)
    // The first byte says where the scan ends and its .label begins (in 16-byte points).
    if (bytes.empty()) return 0;
    const std::size_t split = std::min<std::size_t>(bytes.size() - 1, static_cast<std::size_t>(data[0]) * 16);
    const auto cloud = dvs::parse_kitti(bytes.subspan(1, split), "fuzz.bin", bytes.subspan(1 + split), "fuzz.label");
    cloud.check_consistent("fuzz");
#elif defined(DVS_FUZZ_SEMANTIC3D)
    // The first byte is the point count the .labels file must match.
    if (bytes.empty()) return 0;
    const std::string_view text(reinterpret_cast<const char*>(data) + 1, size - 1);
    (void)dvs::parse_label_lines(text, "fuzz.labels", data[0]);
#elif defined(DVS_FUZZ_CLASSMAP)
    const auto map = dvs::ClassMap::parse(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.csv");
    for (dvs::index_t c = 0; c < map.num_classes(); ++c) (void)map.name(c);
#elif defined(DVS_FUZZ_CONFIG)
    // As dvs train --config reads it: JSON, then every setting checked.
    const nlohmann::json j = dvs::parse_json_text(std::string_view(reinterpret_cast<const char*>(data), size), "fuzz.json");
    dvs::TrainConfig config;
    dvs::update_from_json(config, j, "fuzz.json");
    config.check();
#else
#error "define one of DVS_FUZZ_PLY, _LAS, _CSV, _NPY, _SAFETENSORS, _KITTI, _SEMANTIC3D, _CLASSMAP, _CONFIG"
#endif
  } catch (const dvs::error&) {
  }
  return 0;
}
