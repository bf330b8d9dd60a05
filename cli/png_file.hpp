#pragma once
// write_png(): encodes a RasterImage with libpng into memory, then writes it atomically, so a
// failed or interrupted write never leaves a partial picture behind.
#include <png.h>

#include <cstdint>
#include <string>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/pipeline/raster_image.hpp"

namespace dvs_cli {

inline void write_png(const std::string& path, const dvs::RasterImage& image) {
  png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
  if (png == nullptr) dvs::fail(path, "libpng could not start");
  png_infop info = png_create_info_struct(png);
  std::vector<std::uint8_t> bytes;
  // libpng reports errors by longjmp; no C++ object with a destructor is created after this point
  // inside the guarded region except `bytes`, which outlives it.
  if (setjmp(png_jmpbuf(png))) {
    png_destroy_write_struct(&png, &info);
    dvs::fail(path, "PNG encoding failed");
  }
  png_set_write_fn(
      png, &bytes,
      [](png_structp p, png_bytep data, png_size_t n) {
        auto* out = static_cast<std::vector<std::uint8_t>*>(png_get_io_ptr(p));
        out->insert(out->end(), data, data + n);
      },
      nullptr);
  png_set_IHDR(png, info, static_cast<png_uint_32>(image.width()), static_cast<png_uint_32>(image.height()), 8,
               PNG_COLOR_TYPE_RGB, PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
  png_write_info(png, info);
  const std::uint8_t* rows = image.pixels().data();
  for (dvs::index_t y = 0; y < image.height(); ++y)
    png_write_row(png, const_cast<png_bytep>(rows + 3 * y * image.width()));
  png_write_end(png, nullptr);
  png_destroy_write_struct(&png, &info);
  dvs::AtomicFile file(path);
  file.write(bytes.data(), bytes.size());
  file.commit();
}

}  // namespace dvs_cli
