#include <doctest/doctest.h>

#include <cstring>
#include <string>
#include <vector>

#include "dvs/core/random.hpp"
#include "dvs/io/npy.hpp"
#include "io_test_util.hpp"

using dvs::NpyArray;
using dvs::NpyDtype;
using dvs::index_t;

namespace {

std::span<const std::byte> as_bytes(const std::string& s) {
  return {reinterpret_cast<const std::byte*>(s.data()), s.size()};
}

/// A hand-built .npy image: version 1 header with the given dict, then raw data bytes.
std::string npy_image(const std::string& dict, const std::string& data, int version = 1) {
  std::string header = dict;
  const std::size_t prefix = version == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 16 != 0) header += ' ';
  header += '\n';
  std::string out("\x93NUMPY", 6);
  out += static_cast<char>(version);
  out += '\0';
  for (std::size_t b = 0; b < (version == 1 ? 2u : 4u); ++b) out += static_cast<char>((header.size() >> (8 * b)) & 0xFF);
  return out + header + data;
}

std::string error_of(const std::string& image) {
  try {
    (void)dvs::parse_npy(as_bytes(image), "test.npy");
  } catch (const dvs::error& e) {
    return e.what();
  }
  return {};
}

}  // namespace

TEST_CASE("npy: float32 grid batch round trip keeps shape, dtype and every value") {
  dvs::test::TempDir dir;
  dvs::Rng rng(7);
  const std::vector<index_t> shape{2, 3, 4, 4, 4};
  std::vector<float> values(2 * 3 * 64);
  for (auto& v : values) v = static_cast<float>(rng.normal());
  dvs::write_npy(dir.file("grid.npy"), std::span<const float>(values), shape);

  const std::string raw = dvs::test::read_bytes(dir.file("grid.npy"));
  const auto header_len = static_cast<unsigned char>(raw[8]) | (static_cast<unsigned char>(raw[9]) << 8);
  CHECK((10 + header_len) % 64 == 0);
  CHECK(raw.find("'descr': '<f4'") != std::string::npos);
  CHECK(raw.find("'shape': (2, 3, 4, 4, 4)") != std::string::npos);

  const NpyArray a = dvs::read_npy(dir.file("grid.npy"));
  CHECK(a.dtype == NpyDtype::f4);
  CHECK(a.shape == shape);
  REQUIRE(a.size() == static_cast<index_t>(values.size()));
  const auto read = a.values<float>();
  CHECK(std::memcmp(read.data(), values.data(), values.size() * sizeof(float)) == 0);
  CHECK(a.to_float() == values);
  CHECK_THROWS_AS((void)a.values<double>(), dvs::error);
}

TEST_CASE("npy: int32 and uint8 round trips, 1-d shape written as (n,)") {
  dvs::test::TempDir dir;
  const std::vector<std::int32_t> ints{-5, 0, 7, 2147483647, -2147483647 - 1};
  dvs::write_npy(dir.file("i.npy"), std::span<const std::int32_t>(ints), {5});
  CHECK(dvs::test::read_bytes(dir.file("i.npy")).find("(5,)") != std::string::npos);
  const auto a = dvs::read_npy(dir.file("i.npy"));
  CHECK(a.dtype == NpyDtype::i4);
  CHECK(a.to_int32() == ints);

  const std::vector<std::uint8_t> bytes{0, 1, 254, 255, 3, 9};
  dvs::write_npy(dir.file("u.npy"), std::span<const std::uint8_t>(bytes), {2, 3});
  const auto b = dvs::read_npy(dir.file("u.npy"));
  CHECK(b.dtype == NpyDtype::u1);
  CHECK(b.shape == std::vector<index_t>{2, 3});
  CHECK(std::vector<std::uint8_t>(b.values<std::uint8_t>().begin(), b.values<std::uint8_t>().end()) == bytes);

  // The generic writer keeps any dtype, including 0-d arrays.
  NpyArray d = NpyArray::zeros(NpyDtype::f8, {});
  d.values<double>()[0] = 512345.678;
  dvs::write_npy(dir.file("d.npy"), d);
  const auto e = dvs::read_npy(dir.file("d.npy"));
  CHECK(e.shape.empty());
  CHECK(e.to_double() == std::vector<double>{512345.678});
}

TEST_CASE("npy: big-endian and version 2 headers decode to host values") {
  // >i2 values 1, -2, 258 and >f4 1.5 written byte by byte.
  const std::string be_i2 = npy_image("{'descr': '>i2', 'fortran_order': False, 'shape': (3,), }",
                                      std::string("\x00\x01\xFF\xFE\x01\x02", 6));
  const auto a = dvs::parse_npy(as_bytes(be_i2));
  CHECK(a.to_int32() == std::vector<std::int32_t>{1, -2, 258});
  const std::string be_f4 = npy_image("{'descr': '>f4', 'fortran_order': False, 'shape': (1, 1), }",
                                      std::string("\x3F\xC0\x00\x00", 4), 2);
  const auto b = dvs::parse_npy(as_bytes(be_f4));
  CHECK(b.shape == std::vector<index_t>{1, 1});
  CHECK(b.to_float() == std::vector<float>{1.5f});
  const std::string le_u8 = npy_image("{\"descr\": \"<u8\", \"shape\": (2,), \"fortran_order\": False}",
                                      std::string("\x05\0\0\0\0\0\0\0\xFF\xFF\xFF\xFF\xFF\xFF\xFF\xFF", 16));
  const auto c = dvs::parse_npy(as_bytes(le_u8));
  CHECK(c.values<std::uint64_t>()[1] == ~std::uint64_t{0});
  CHECK_THROWS_WITH_AS((void)c.to_int64(), doctest::Contains("does not fit"), dvs::error);
  CHECK(c.to_double()[0] == 5.0);
}

TEST_CASE("npy: bad inputs are errors naming the file and what was expected") {
  const std::string ok_dict = "{'descr': '<f4', 'fortran_order': False, 'shape': (2,), }";
  CHECK(error_of(npy_image(ok_dict, std::string(8, '\0'))).empty());
  CHECK(error_of("hello world, not npy").find("test.npy: byte 0: not an .npy file") == 0);
  CHECK(error_of(npy_image(ok_dict, std::string(7, '\0'))).find("needs 8 data bytes, the file has 7") != std::string::npos);
  CHECK(error_of(npy_image(ok_dict, std::string(9, '\0'))).find("the file has 9") != std::string::npos);
  CHECK(error_of(npy_image("{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }", std::string(8, '\0')))
            .find("Fortran-order arrays are not supported") != std::string::npos);
  CHECK(error_of(npy_image("{'descr': '<c8', 'fortran_order': False, 'shape': (1,), }", std::string(8, '\0')))
            .find("unsupported dtype '<c8'") != std::string::npos);
  CHECK(error_of(npy_image("{'descr': [('a', '<f4')], 'fortran_order': False, 'shape': (1,), }", std::string(4, '\0')))
            .find("structured dtypes") != std::string::npos);
  // A tiny file claiming 10^12 x 10^12 elements: refused before any allocation.
  CHECK(error_of(npy_image("{'descr': '<f8', 'fortran_order': False, 'shape': (1000000000000, 1000000000000), }", "abc"))
            .find("needs more data bytes") != std::string::npos);
  CHECK(error_of(npy_image("{'descr': '<f4', 'fortran_order': False, 'shape': (2,, }", "")).find("npy header") != std::string::npos);
  std::string truncated = npy_image(ok_dict, std::string(8, '\0')).substr(0, 30);
  CHECK(error_of(truncated).find("header claims") != std::string::npos);
  std::string bad_version = npy_image(ok_dict, std::string(8, '\0'));
  bad_version[6] = 9;
  CHECK(error_of(bad_version).find("byte 6: unsupported .npy format version 9") != std::string::npos);
  CHECK_THROWS_WITH_AS((void)dvs::read_npy("/nonexistent/file.npy"), doctest::Contains("/nonexistent/file.npy"), dvs::error);
}

TEST_CASE("npy: a failed write leaves no file behind") {
  dvs::test::TempDir dir;
  const std::vector<float> v{1, 2, 3};
  CHECK_THROWS_AS(dvs::write_npy(dir.file("bad.npy"), std::span<const float>(v), {2, 2}), dvs::error);
  CHECK(dir.files().empty());
  CHECK_THROWS_AS(dvs::write_npy("/nonexistent-folder/x.npy", std::span<const float>(v), {3}), dvs::error);
}
