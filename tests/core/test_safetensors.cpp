#include <doctest/doctest.h>

#include <cstring>
#include <filesystem>

#include "dvs/io/safetensors.hpp"
#include "support/temp_dir.hpp"

using namespace dvs;

namespace {
std::vector<std::byte> with_header(const std::string& json, std::size_t data_bytes) {
  std::vector<std::byte> out(8 + json.size() + data_bytes);
  const std::uint64_t n = json.size();
  std::memcpy(out.data(), &n, 8);
  std::memcpy(out.data() + 8, json.data(), json.size());
  return out;
}
std::string error_of(const std::vector<std::byte>& bytes) {
  try {
    SafetensorsFile::parse_bytes(bytes, "test.safetensors");
  } catch (const dvs::error& e) {
    return e.what();
  }
  return "";
}
}  // namespace

TEST_CASE("safetensors: write then read every tensor, dtype and metadata back") {
  const dvs::test::TempDir dir("safetensors");
  const std::string path = dir.file("roundtrip.safetensors");
  SafetensorsWriter w;
  const std::vector<float> f{1.5f, -2.0f, 3.25f, 0.0f, 5.0f, 6.0f};
  const std::vector<std::int32_t> i{-1, 7, 9};
  w.add_floats("b.weights", {2, 3}, f);
  w.add("a.labels", "I32", {3}, i.data(), i.size() * 4);
  w.add_floats("scalar", {}, std::vector<float>{42.0f});
  w.set_metadata("format", "test");
  w.write(path);
  const auto file = SafetensorsFile::read(path);
  CHECK(file.floats("b.weights") == f);
  CHECK(file.int32s("a.labels") == i);
  CHECK(file.floats("scalar") == std::vector<float>{42.0f});
  CHECK(file.entry("b.weights").shape == std::vector<index_t>{2, 3});
  CHECK(file.meta("format") == "test");
  CHECK_THROWS_AS(file.int32s("b.weights"), dvs::error);
  CHECK_THROWS_AS(file.floats("nope"), dvs::error);
  // The header is padded to 8 bytes, as the reference writer does.
  std::uint64_t header = 0;
  {
    std::FILE* fp = std::fopen(path.c_str(), "rb");
    REQUIRE(fp != nullptr);
    REQUIRE(std::fread(&header, 8, 1, fp) == 1);
    std::fclose(fp);
  }
  CHECK(header % 8 == 0);
}

TEST_CASE("safetensors: malformed files are errors naming the file and the problem") {
  CHECK(error_of(std::vector<std::byte>(3)).find("too short") != std::string::npos);
  CHECK(error_of(with_header("{", 0)).find("not valid JSON") != std::string::npos);
  CHECK(error_of(with_header("[]", 0)).find("not a JSON object") != std::string::npos);
  CHECK(error_of(with_header(R"({"t":{"dtype":"F99","shape":[1],"data_offsets":[0,4]}})", 4)).find("unknown dtype") !=
        std::string::npos);
  CHECK(error_of(with_header(R"({"t":{"dtype":"F32","shape":[-1],"data_offsets":[0,4]}})", 4)).find("negative") !=
        std::string::npos);
  CHECK(error_of(with_header(R"({"t":{"dtype":"F32","shape":[2],"data_offsets":[0,4]}})", 4)).find("expected 8") !=
        std::string::npos);
  CHECK(error_of(with_header(R"({"t":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", 4)).find("outside the data block") !=
        std::string::npos);
  CHECK(error_of(with_header(R"({"t":{"dtype":"F32","shape":[2],"data_offsets":[0,8]},"u":{"dtype":"F32","shape":[1],"data_offsets":[4,8]}})", 8))
            .find("overlap") != std::string::npos);
  CHECK(error_of(with_header(R"({"t":{"dtype":"F32","shape":[1000000000000,1000000000000],"data_offsets":[0,4]}})", 4))
            .find("absurdly large") != std::string::npos);
  CHECK(error_of(with_header(R"({"__metadata__":{"k":3}})", 0)).find("not a string") != std::string::npos);
  auto huge = with_header("{}", 0);
  const std::uint64_t n = 1ULL << 60;
  std::memcpy(huge.data(), &n, 8);
  const std::string msg = error_of(huge);
  CHECK(msg.find("test.safetensors") != std::string::npos);
  CHECK(msg.find("exceeds the file") != std::string::npos);
}
