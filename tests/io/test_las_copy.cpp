// write_classified_las: every byte of the input kept but the classification, the new dimensions
// described and readable, on hand-built files of point formats 1, 3, 6, 7, 8 with VLRs, extra
// bytes and EVLRs; the real LAS file under $DVS_DATA_DIR; and PDAL's view of the output.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "dvs/io/byte_order.hpp"
#include "dvs/io/las.hpp"
#include "dvs/io/las_copy.hpp"
#include "dvs/io/mapped_file.hpp"
#include "dvs/io/write_cloud.hpp"
#include "cloud_test_util.hpp"
#include "io_test_util.hpp"

using dvs::test::bytes_of;
using dvs::test::put;

using dvs::test::error_message;

namespace {


std::string vlr(const char* user, std::uint16_t id, const std::string& payload, bool extended = false) {
  std::string v(extended ? 60 : 54, '\0');
  std::memcpy(v.data() + 2, user, std::strlen(user));
  put<std::uint16_t>(v, 18, id);
  if (extended) put<std::uint64_t>(v, 20, payload.size());
  else put<std::uint16_t>(v, 20, static_cast<std::uint16_t>(payload.size()));
  std::memcpy(v.data() + (extended ? 28 : 22), "test record", 11);
  return v + payload;
}

std::string descriptor(const char* name, int type) {
  const auto d = dvs::extra_bytes_descriptor(name, type, 0, "from the input");
  return std::string(reinterpret_cast<const char*>(d.data()), d.size());
}

struct Spec {
  int format = 6, minor = 4;
  bool described = true;       // an Extra Bytes record for `height` (f32) and `flags` (u8)
  bool eb_in_evlr = false;     // ... as an EVLR
  std::size_t undescribed = 0; // extra bytes after those that no descriptor covers
  bool evlr = false;           // an EVLR after the points
  std::size_t padding = 0;     // bytes between the last VLR and the points
};

/// A LAS file of `n` records filled with varied bytes (coordinates, flags, GPS time, colours
/// and extra bytes alike), with a WKT and a GeoTIFF VLR, as `spec` says.
std::string make_las(const Spec& spec, std::size_t n) {
  const std::size_t header = spec.minor >= 4 ? 375 : spec.minor == 3 ? 235 : 227;
  const std::size_t record = dvs::las_record_sizes[static_cast<std::size_t>(spec.format)] + (spec.described ? 5 : 0) + spec.undescribed;
  std::string vlrs = vlr("LASF_Projection", 2112, "PROJCS[\"WGS 84 / UTM zone 32N\",GEOGCS[\"WGS 84\"]]") +
                     vlr("LASF_Projection", 34735, std::string("\x01\x00\x01\x00\x00\x00\x01\x00", 8));
  const std::string eb_payload = descriptor("height", 9) + descriptor("flags", 1);
  std::uint32_t vlr_count = 2;
  if (spec.described && !spec.eb_in_evlr) vlrs += vlr("LASF_Spec", 4, eb_payload), ++vlr_count;
  std::string s(header, '\0');
  std::memcpy(s.data(), "LASF", 4);
  put<std::uint16_t>(s, 4, 77);  // file source id
  s[24] = 1;
  s[25] = static_cast<char>(spec.minor);
  std::memcpy(s.data() + 26, "hand", 4);
  put<std::uint16_t>(s, 94, static_cast<std::uint16_t>(header));
  put<std::uint32_t>(s, 96, static_cast<std::uint32_t>(header + vlrs.size() + spec.padding));
  put<std::uint32_t>(s, 100, vlr_count);
  s[104] = static_cast<char>(spec.format);
  put<std::uint16_t>(s, 105, static_cast<std::uint16_t>(record));
  if (spec.format < 6) put<std::uint32_t>(s, 107, static_cast<std::uint32_t>(n));
  for (int a = 0; a < 3; ++a) {
    put(s, 131 + 8 * static_cast<std::size_t>(a), 0.001);
    put(s, 155 + 8 * static_cast<std::size_t>(a), 1000.0 * a);
  }
  if (spec.minor >= 4) put<std::uint64_t>(s, 247, n);
  s += vlrs;
  for (std::size_t k = 0; k < spec.padding; ++k) s += static_cast<char>(0xDD - k);
  std::uint32_t state = 12345u + static_cast<std::uint32_t>(spec.format);
  for (std::size_t i = 0; i < n * record; ++i) {
    state = state * 1664525u + 1013904223u;
    s += static_cast<char>(state >> 24);
  }
  std::uint32_t evlrs = 0;
  const std::size_t evlr_at = s.size();
  if (spec.eb_in_evlr) s += vlr("LASF_Spec", 4, eb_payload, true), ++evlrs;
  if (spec.evlr) s += vlr("dvs_test", 7, std::string(100, 'e'), true), ++evlrs;
  if (evlrs > 0) {
    put<std::uint64_t>(s, 235, evlr_at);
    put<std::uint32_t>(s, 243, evlrs);
  }
  return s;
}


struct Columns {
  std::vector<float> cls, confidence, prob;
  std::vector<std::uint8_t> codes;
  std::vector<dvs::LasExtraColumn> list;
  Columns(std::size_t n, int salt) : cls(n), confidence(n), prob(n), codes(n) {
    for (std::size_t i = 0; i < n; ++i) {
      cls[i] = static_cast<float>((i + static_cast<std::size_t>(salt)) % 5);
      confidence[i] = 0.25f + 0.001f * static_cast<float>(i) + 0.1f * static_cast<float>(salt);
      prob[i] = 1.0f - confidence[i];
      codes[i] = static_cast<std::uint8_t>((i * 7 + static_cast<std::size_t>(salt)) % 256);  // also >= 32
    }
    list = {{"dvs_class", dvs::LasType::uint8, "dvs class index", cls},
            {"confidence", dvs::LasType::float32, "", confidence},
            {"prob_ground", dvs::LasType::float32, "", prob}};
  }
};

/// Checks `out` against `in` after write_classified_las with `c`: see the file comment.
void check_copy(const std::string& in, const std::string& out, const Columns& c, bool appended) {
  const auto a = dvs::parse_las_header(bytes_of(in), "in");
  const auto b = dvs::parse_las_header(bytes_of(out), "out");
  const std::size_t n = a.point_count;
  REQUIRE(b.point_count == n);
  CHECK(b.version_minor == a.version_minor);
  CHECK(b.point_format == a.point_format);
  CHECK(b.record_length == a.record_length + (appended ? 9 : 0));
  // Header: only the point offset, VLR count, record length and EVLR start may differ.
  for (std::size_t k = 0; k < a.header_size; ++k) {
    const bool may_change = (k >= 96 && k < 104) || k == 105 || k == 106 || (k >= 235 && k < 243);
    if (!may_change && in[k] != out[k]) FAIL_CHECK("header byte " << k << " changed");
  }
  // VLRs: each the same bytes, the Extra Bytes one grown by whole descriptors at its end.
  const auto va = dvs::las_vlrs(bytes_of(in), a.layout(), "in", true);
  const auto vb = dvs::las_vlrs(bytes_of(out), b.layout(), "out", true);
  const bool had_eb = std::any_of(va.begin(), va.end(), [](const dvs::LasVlr& v) { return v.is_extra_bytes(); });
  REQUIRE(vb.size() == va.size() + (had_eb || !appended ? 0 : 1));
  // Appended: three descriptors, after one for the bytes the input leaves undescribed.
  const auto dims_a = dvs::las_extra_dims(bytes_of(in), a, "in", true);
  const std::size_t standard = dvs::las_record_sizes[static_cast<std::size_t>(a.point_format)];
  const std::size_t described = dims_a.empty() ? standard : dims_a.back().offset + dims_a.back().size;
  const std::size_t grown = appended ? 192 * (3 + (a.record_length > described ? 1 : 0)) : 0;
  const bool added = vb.size() > va.size();
  const auto plain = static_cast<std::size_t>(std::count_if(va.begin(), va.end(), [](const dvs::LasVlr& v) { return !v.extended; }));
  for (std::size_t k = 0; k < vb.size(); ++k) {
    CAPTURE(k);
    if (added && k == plain) {  // the new Extra Bytes VLR, last of the VLRs
      CHECK(vb[k].is_extra_bytes());
      CHECK(!vb[k].extended);
      CHECK(vb[k].payload_size == grown);
      continue;
    }
    const std::size_t j = added && k > plain ? k - 1 : k;
    CHECK(vb[k].user_id == va[j].user_id);
    CHECK(vb[k].record_id == va[j].record_id);
    CHECK(vb[k].extended == va[j].extended);
    const std::string pa = in.substr(va[j].payload_at, va[j].payload_size);
    const std::string pb = out.substr(vb[k].payload_at, vb[k].payload_size);
    if (va[j].is_extra_bytes()) {
      CHECK(pb.substr(0, pa.size()) == pa);
      CHECK(pb.size() == pa.size() + grown);
    } else {
      CHECK(pb == pa);
    }
    CHECK(in.substr(va[j].header_at, 20) == out.substr(vb[k].header_at, 20));
  }
  // Bytes between the VLRs and the points.
  std::size_t vlr_end_a = a.header_size, vlr_end_b = b.header_size;
  for (const auto& v : va) if (!v.extended) vlr_end_a = v.payload_at + v.payload_size;
  for (const auto& v : vb) if (!v.extended) vlr_end_b = v.payload_at + v.payload_size;
  CHECK(in.substr(vlr_end_a, a.point_offset - vlr_end_a) == out.substr(vlr_end_b, b.point_offset - vlr_end_b));

  // Records: every byte the same but the classification; the new dimensions read back.
  const auto dims = dvs::las_extra_dims(bytes_of(out), b, "out", true);
  const dvs::LasExtraDim* found[3] = {nullptr, nullptr, nullptr};
  for (const auto& d : dims)
    for (std::size_t k = 0; k < 3; ++k)
      if (d.name == c.list[k].name) found[k] = &d;
  REQUIRE(found[0] != nullptr);
  REQUIRE(found[1] != nullptr);
  REQUIRE(found[2] != nullptr);
  CHECK(found[0]->data_type == 1);
  CHECK(found[1]->data_type == 9);
  CHECK(found[0]->description == "dvs class index");
  const bool legacy = a.point_format < 6;
  // Bytes of the dimensions written (in place when the input had them already).
  std::vector<bool> written(a.record_length, false);
  for (const auto* d : found)
    for (std::size_t k = d->offset; k < d->offset + d->size && k < a.record_length; ++k) written[k] = true;
  CHECK(std::count(written.begin(), written.end(), true) == (appended ? 0 : 9));
  std::size_t bad = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const char* ra = in.data() + a.point_offset + i * a.record_length;
    const char* rb = out.data() + b.point_offset + i * b.record_length;
    for (std::size_t k = 0; k < a.record_length; ++k) {
      const auto x = static_cast<unsigned char>(ra[k]), y = static_cast<unsigned char>(rb[k]);
      if (legacy && k == 15) {
        const unsigned expect = c.codes[i] < 32 ? c.codes[i] : 1u;
        bad += (x & 0xE0u) != (y & 0xE0u) || (y & 0x1Fu) != expect;
      } else if (!legacy && k == 16) {
        bad += y != c.codes[i];
      } else if (!written[k]) {
        bad += x != y;
      }
    }
    const auto* rec = reinterpret_cast<const std::byte*>(rb);
    bad += dvs::read_extra_value(rec, *found[0]) != c.cls[i];
    bad += dvs::read_extra_value(rec, *found[1]) != c.confidence[i];
    bad += dvs::read_extra_value(rec, *found[2]) != c.prob[i];
  }
  CHECK(bad == 0);
  CHECK(out.size() == in.size() + grown + n * (b.record_length - a.record_length) + (added ? 54 : 0));
}

}  // namespace

TEST_CASE("las copy: formats 1, 3, 6, 7, 8 with VLRs, extra bytes and EVLRs keep every byte but the classification") {
  dvs::test::TempDir dir;
  const std::size_t n = 300;
  std::vector<Spec> specs;
  for (int format : {1, 3}) {
    specs.push_back({format, 2, true, false, 0, false, 0});
    specs.push_back({format, 2, false, false, 0, false, 0});  // no extra bytes, no Extra Bytes VLR
    specs.push_back({format, 3, true, false, 3, false, 6});   // undescribed bytes too, padding
    specs.push_back({format, 4, true, false, 0, true, 0});    // LAS 1.4 with an EVLR
  }
  for (int format : {6, 7, 8}) {
    specs.push_back({format, 4, true, false, 0, true, 2});
    specs.push_back({format, 4, false, false, 7, false, 0});  // extra bytes without any descriptor
    specs.push_back({format, 4, true, true, 0, true, 0});     // the Extra Bytes record is an EVLR
  }
  for (const auto& spec : specs) {
    CAPTURE(spec.format);
    CAPTURE(spec.minor);
    CAPTURE(spec.described);
    CAPTURE(spec.eb_in_evlr);
    CAPTURE(spec.undescribed);
    const std::string in = make_las(spec, n);
    dvs::test::write_bytes(dir.file("in.las"), in);
    const Columns c(n, 0);
    dvs::write_classified_las(dir.file("in.las"), dir.file("out.las"), c.codes, c.list);
    const std::string out = dvs::test::read_bytes(dir.file("out.las"));
    check_copy(in, out, c, true);
    if (spec.described) {  // the input's own dimensions still read back at their place
      const auto dims = dvs::las_extra_dims(bytes_of(out), dvs::parse_las_header(bytes_of(out), "out"), "out", true);
      REQUIRE(dims.size() >= 5);
      CHECK(dims[0].name == "height");
      CHECK(dims[1].name == "flags");
      CHECK(dims[0].offset == dvs::las_record_sizes[static_cast<std::size_t>(spec.format)]);
    }
    // Read back as a cloud: the dimensions are attributes, `class` finds dvs_class.
    const auto cloud = dvs::read_las(dir.file("out.las"), "class");
    REQUIRE(cloud.size() == static_cast<dvs::index_t>(n));
    CHECK(cloud.labels[3] == static_cast<int>(c.cls[3]));
    REQUIRE(cloud.find_attribute("confidence") != nullptr);
    CHECK(cloud.find_attribute("confidence")->values == c.confidence);
    CHECK(dvs::read_las(dir.file("out.las")).labels[9] == (spec.format < 6 ? (c.codes[9] < 32 ? c.codes[9] : 1) : c.codes[9]));

    // Classifying the output again overwrites the same dimensions in place.
    const Columns again(n, 1);
    dvs::write_classified_las(dir.file("out.las"), dir.file("out2.las"), again.codes, again.list);
    check_copy(out, dvs::test::read_bytes(dir.file("out2.las")), again, false);
  }
  CHECK(dvs::test::file_count(dir) == 3);
}

TEST_CASE("las copy: bad input and mismatched columns are errors that leave nothing behind") {
  dvs::test::TempDir dir;
  const std::size_t n = 10;
  std::string in = make_las({6, 4, true, false, 0, true, 0}, n);
  dvs::test::write_bytes(dir.file("in.las"), in);
  const Columns c(n, 0);
  const std::vector<std::uint8_t> short_codes(n - 1, 2);
  CHECK(error_message([&] { dvs::write_classified_las(dir.file("in.las"), dir.file("o.las"), short_codes, c.list); })
            .find("9 class codes for 10 points") != std::string::npos);
  std::vector<dvs::LasExtraColumn> clash{{"height", dvs::LasType::uint8, "", c.cls}};
  CHECK(error_message([&] { dvs::write_classified_las(dir.file("in.las"), dir.file("o.las"), c.codes, clash); })
            .find("already has an extra-bytes dimension 'height' of data type 9") != std::string::npos);
  std::vector<dvs::LasExtraColumn> twice{c.list[1], c.list[1]};
  CHECK(error_message([&] { dvs::write_classified_las(dir.file("in.las"), dir.file("o.las"), c.codes, twice); })
            .find("'confidence' is given twice") != std::string::npos);
  // A VLR running into the points, an EVLR past the end, descriptors wider than the records.
  std::string bad_vlr = in;
  put<std::uint16_t>(bad_vlr, 375 + 20, 60000);
  dvs::test::write_bytes(dir.file("bad.las"), bad_vlr);
  CHECK(error_message([&] { dvs::write_classified_las(dir.file("bad.las"), dir.file("o.las"), c.codes, c.list); })
            .find("bad.las: byte 395: VLR 0 ('LASF_Projection' 2112) of 60000 bytes runs into the point data") != std::string::npos);
  std::string bad_evlr = in;
  put<std::uint64_t>(bad_evlr, 235, in.size() + 5);
  dvs::test::write_bytes(dir.file("bad.las"), bad_evlr);
  CHECK(error_message([&] { dvs::write_classified_las(dir.file("bad.las"), dir.file("o.las"), c.codes, c.list); })
            .find("byte 235: start of the first EVLR") != std::string::npos);
  std::string narrow = make_las({6, 4, true, false, 0, false, 0}, n);
  put<std::uint16_t>(narrow, 105, 32);  // 30 + 2 bytes, the descriptors say 5
  dvs::test::write_bytes(dir.file("bad.las"), narrow);
  CHECK(error_message([&] { dvs::write_classified_las(dir.file("bad.las"), dir.file("o.las"), c.codes, c.list); })
            .find("describes 5 bytes per point, the records carry 2") != std::string::npos);
  CHECK(dvs::test::file_count(dir) == 2);
}

TEST_CASE("las: write_las from any cloud writes ASPRS codes, dvs_class and every other attribute as extra bytes") {
  dvs::test::TempDir dir;
  dvs::PointCloud c;
  for (int i = 0; i < 5; ++i) c.push_back(500000.0 + i, 5400000.0 + i, 10.0 + i);
  c.labels = {0, 1, 2, 1, 0};
  c.set_attribute("intensity", {1, 2, 3, 4, 5});
  c.set_attribute("confidence", {0.5f, 0.75f, 1.0f, 0.25f, 0.125f});
  c.set_attribute("prob_a_class_name_far_longer_than_thirty_two", {1, 2, 3, 4, 5});
  dvs::LasWriteOptions options;
  options.class_codes = {2, 6, 64};
  dvs::write_las(dir.file("c.las"), c, options);
  const std::string raw = dvs::test::read_bytes(dir.file("c.las"));
  const auto h = dvs::parse_las_header(bytes_of(raw), "c.las");
  CHECK(h.vlr_count == 1);
  CHECK(h.record_length == 30 + 1 + 4 + 4);
  const auto dims = dvs::las_extra_dims(bytes_of(raw), h, "c.las", true);
  REQUIRE(dims.size() == 3);
  CHECK(dims[0].name == "dvs_class");
  CHECK(dims[0].data_type == 1);
  CHECK(dims[1].name == "confidence");
  CHECK(dims[2].name == "prob_a_class_name_far_longer_tha");
  const auto back = dvs::read_las(dir.file("c.las"));
  CHECK(back.labels == std::vector<std::int32_t>{2, 6, 64, 6, 2});
  CHECK(back.find_attribute("dvs_class")->values == std::vector<float>{0, 1, 2, 1, 0});
  CHECK(back.find_attribute("confidence")->values == c.find_attribute("confidence")->values);
  CHECK(back.find_attribute("intensity")->values == c.find_attribute("intensity")->values);
  CHECK(dvs::read_las(dir.file("c.las"), "class").labels == c.labels);
  c.labels[4] = 3;
  CHECK(error_message([&] { dvs::write_las(dir.file("bad.las"), c, options); }).find("point 4 has class 3, outside the 3 class codes") !=
        std::string::npos);
  CHECK(dvs::test::file_count(dir) == 1);
}

TEST_CASE("las copy: the real LAS files under DVS_DATA_DIR keep every byte but the classification" *
          doctest::test_suite("real_data")) {
  DVS_REQUIRE_DATA(root);
  const std::string path = root + "/odm_semantic3d/brighton_small.las";
  REQUIRE_MESSAGE(dvs::file_exists(path), path << " is missing from DVS_DATA_DIR");
  dvs::test::TempDir dir;
  const dvs::MappedFile file(path);
  const auto h = dvs::parse_las_header(file.bytes(), path);
  const std::size_t n = h.point_count;
  Columns c(n, 0);
  dvs::write_classified_las(path, dir.file("out.las"), c.codes, c.list);
  const std::string in(reinterpret_cast<const char*>(file.bytes().data()), file.size());
  check_copy(in, dvs::test::read_bytes(dir.file("out.las")), c, true);
}

TEST_CASE("las copy: PDAL reads the new dimensions by name and the ASPRS codes" * doctest::test_suite("pdal")) {
  if (std::system("command -v pdal > /dev/null 2>&1") != 0)
    DVS_SKIP_WITHOUT_TOOL("pdal is not installed (Debian bookworm does not package it); PDAL's view was not checked");
  dvs::test::TempDir dir;
  const std::size_t n = 20;
  for (const Spec& spec : {Spec{3, 2, true, false, 0, false, 0}, Spec{7, 4, true, false, 0, true, 0}}) {
    CAPTURE(spec.format);
    dvs::test::write_bytes(dir.file("in.las"), make_las(spec, n));
    const Columns c(n, 0);
    dvs::write_classified_las(dir.file("in.las"), dir.file("out.las"), c.codes, c.list);
    const std::string command = "pdal translate " + dir.file("out.las") + " " + dir.file("out.txt") +
                                " --writers.text.order=Classification,dvs_class,confidence,prob_ground,height" +
                                " --writers.text.keep_unspecified=false --writers.text.precision=6 > /dev/null 2>&1";
    REQUIRE(std::system(command.c_str()) == 0);
    const std::string text = dvs::test::read_bytes(dir.file("out.txt"));
    std::remove(dir.file("out.txt").c_str());
    REQUIRE(text.find('\n') != std::string::npos);
    const std::string head = text.substr(0, text.find('\n'));
    for (const char* name : {"Classification", "dvs_class", "confidence", "prob_ground", "height"}) CHECK_MESSAGE(head.find(name) != std::string::npos, name);
    // Row 5: code 35 (format 3: 1, it does not fit 5 bits), class 0, confidence 0.255.
    std::size_t at = 0;
    for (int line = 0; line < 6; ++line) at = text.find('\n', at) + 1;
    std::vector<double> row;
    for (const char* p = text.c_str() + at; *p != '\n' && *p != '\0';) {
      char* end = nullptr;
      row.push_back(std::strtod(p, &end));
      REQUIRE(end != p);
      p = *end == ',' ? end + 1 : end;
    }
    REQUIRE(row.size() == 5);
    CHECK(row[0] == (spec.format < 6 ? 1 : 35));
    CHECK(row[1] == 0);
    CHECK(row[2] == doctest::Approx(0.255).epsilon(1e-5));
    CHECK(row[3] == doctest::Approx(0.745).epsilon(1e-5));
  }
}

TEST_CASE("write_classified_cloud: the same fields whether the input was LAS or not") {
  dvs::test::TempDir dir;
  const std::size_t n = 40;
  dvs::test::write_bytes(dir.file("in.las"), make_las({3, 2, true, false, 0, false, 0}, n));
  dvs::PointCloud cloud = dvs::read_las(dir.file("in.las"));
  for (std::size_t i = 0; i < n; ++i) cloud.x[i] = cloud.y[i] = cloud.z[i] = static_cast<double>(i);  // the bytes span 4000 km
  dvs::write_cloud(dir.file("in.ply"), cloud);
  std::vector<float> confidence(n);
  for (std::size_t i = 0; i < n; ++i) confidence[i] = 0.5f + 0.01f * static_cast<float>(i);
  cloud.labels.assign(n, 0);
  for (std::size_t i = 0; i < n; ++i) cloud.labels[i] = static_cast<std::int32_t>(i % 3);
  cloud.set_attribute("confidence", confidence);
  const std::vector<std::uint8_t> codes{2, 14, 70};
  for (const char* input : {"in.las", "in.ply"}) {
    CAPTURE(input);
    dvs::write_classified_cloud(dir.file(input), dir.file("out.las"), cloud, codes, {"confidence"});
    const auto back = dvs::read_las(dir.file("out.las"));
    REQUIRE(back.size() == static_cast<dvs::index_t>(n));
    const int format = dvs::parse_las_header(bytes_of(dvs::test::read_bytes(dir.file("out.las"))), "out").point_format;
    CHECK(format == (std::string(input) == "in.las" ? 3 : 7));  // a copy, or written anew
    for (std::size_t i = 0; i < n; ++i) {
      const int code = codes[i % 3];
      CHECK(back.labels[i] == (format < 6 && code >= 32 ? 1 : code));
    }
    CHECK(back.find_attribute("dvs_class")->values[5] == 2.0f);
    CHECK(back.find_attribute("confidence")->values == confidence);
    CHECK(dvs::read_las(dir.file("out.las"), "class").labels == cloud.labels);
  }
  cloud.labels[7] = 3;
  CHECK(error_message([&] { dvs::write_classified_cloud(dir.file("in.las"), dir.file("bad.las"), cloud, codes, {}); })
            .find("point 7 has class 3, outside the 3 class codes") != std::string::npos);
  CHECK(error_message([&] { dvs::write_classified_cloud(dir.file("in.las"), dir.file("bad.las"), cloud, {2, 14, 70, 5}, {"nope"}); })
            .find("no field 'nope'") != std::string::npos);
}
