#pragma once
/// \file
/// RasterImage: an 8-bit RGB picture, and the three pictures the tools draw: a top view of a
/// classified cloud (with a legend of the classes and a scale bar), a confusion matrix (with the
/// class names), and curves of values per epoch (one per run, with a legend). Encoding to PNG is the
/// caller's (the `dvs` program uses libpng), so the library itself needs no image dependency.
#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <iterator>
#include <limits>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/data/point_cloud.hpp"
#include "dvs/eval/confusion_matrix.hpp"

namespace dvs {

using Rgb = std::array<std::uint8_t, 3>;

namespace detail {

/// A 3 x 5 pixel glyph: five rows of three bits, most significant bit on the left. Letters are
/// drawn as capitals (in 3 x 5 pixels capitals read better than lower case); characters without
/// a glyph as blanks. Enough for axis numbers, class names, shares and units without a font
/// dependency.
DVS_INLINE std::array<std::uint8_t, 5> glyph(char ch);
#if DVS_BODIES
DVS_INLINE std::array<std::uint8_t, 5> glyph(char ch) {
  static constexpr std::string_view chars = "0123456789.-_:ABCDEFGHIJKLMNOPQRSTUVWXYZ%/()+,='<>#";
  static constexpr std::uint8_t rows[][5] = {
      {7, 5, 5, 5, 7}, {2, 6, 2, 2, 7}, {7, 1, 7, 4, 7}, {7, 1, 7, 1, 7}, {5, 5, 7, 1, 1},  // 0-4
      {7, 4, 7, 1, 7}, {7, 4, 7, 5, 7}, {7, 1, 1, 1, 1}, {7, 5, 7, 5, 7}, {7, 5, 7, 1, 7},  // 5-9
      {0, 0, 0, 0, 2}, {0, 0, 7, 0, 0}, {0, 0, 0, 0, 7}, {0, 2, 0, 2, 0},                   // . - _ :
      {2, 5, 7, 5, 5}, {6, 5, 6, 5, 6}, {3, 4, 4, 4, 3}, {6, 5, 5, 5, 6}, {7, 4, 6, 4, 7},  // A-E
      {7, 4, 6, 4, 4}, {3, 4, 5, 5, 3}, {5, 5, 7, 5, 5}, {7, 2, 2, 2, 7}, {1, 1, 1, 5, 2},  // F-J
      {5, 5, 6, 5, 5}, {4, 4, 4, 4, 7}, {5, 7, 7, 5, 5}, {6, 5, 5, 5, 5}, {2, 5, 5, 5, 2},  // K-O
      {6, 5, 6, 4, 4}, {2, 5, 5, 6, 3}, {6, 5, 6, 5, 5}, {3, 4, 2, 1, 6}, {7, 2, 2, 2, 2},  // P-T
      {5, 5, 5, 5, 7}, {5, 5, 5, 5, 2}, {5, 5, 7, 7, 5}, {5, 5, 2, 5, 5}, {5, 5, 2, 2, 2},  // U-Y
      {7, 1, 2, 4, 7},                                                                      // Z
      {5, 1, 2, 4, 5}, {1, 1, 2, 4, 4}, {1, 2, 2, 2, 1}, {4, 2, 2, 2, 4}, {0, 2, 7, 2, 0},  // % / ( ) +
      {0, 0, 0, 2, 4}, {0, 7, 0, 7, 0}, {2, 2, 0, 0, 0}, {1, 2, 4, 2, 1}, {4, 2, 1, 2, 4},  // , = ' < >
      {5, 7, 5, 7, 5}};                                                                     // #
  const char up = ch >= 'a' && ch <= 'z' ? static_cast<char>(ch - 'a' + 'A') : ch;
  const std::size_t k = chars.find(up);
  if (k == std::string_view::npos) return {0, 0, 0, 0, 0};
  return {rows[k][0], rows[k][1], rows[k][2], rows[k][3], rows[k][4]};
}
#endif  // DVS_BODIES

}  // namespace detail

class RasterImage {
 public:
  RasterImage(index_t width, index_t height, Rgb background = {255, 255, 255}) : width_(width), height_(height) {
    if (width < 1 || height < 1 || width > 1 << 15 || height > 1 << 15)
      fail("RasterImage", "size " + std::to_string(width) + " x " + std::to_string(height) + " out of range");
    pixels_.resize(static_cast<std::size_t>(3 * width * height));
    for (std::size_t i = 0; i < pixels_.size(); i += 3) std::copy(background.begin(), background.end(), pixels_.begin() + i);
  }
  index_t width() const { return width_; }
  index_t height() const { return height_; }
  /// Row-major RGB bytes, row 0 at the top.
  std::span<const std::uint8_t> pixels() const { return pixels_; }
  Rgb at(index_t x, index_t y) const {
    const auto k = static_cast<std::size_t>(3 * (y * width_ + x));
    return {pixels_[k], pixels_[k + 1], pixels_[k + 2]};
  }
  /// Sets a pixel; coordinates outside the picture are ignored (clipping).
  void set(index_t x, index_t y, Rgb c) {
    if (x < 0 || y < 0 || x >= width_ || y >= height_) return;
    const auto k = static_cast<std::size_t>(3 * (y * width_ + x));
    pixels_[k] = c[0];
    pixels_[k + 1] = c[1];
    pixels_[k + 2] = c[2];
  }
  void fill_rect(index_t x0, index_t y0, index_t x1, index_t y1, Rgb c) {
    for (index_t y = y0; y < y1; ++y)
      for (index_t x = x0; x < x1; ++x) set(x, y, c);
  }
  /// Width in pixels of `text` drawn by text() at `scale`: 4 * scale per character, less the last gap.
  static index_t text_width(std::string_view text, index_t scale) {
    return text.empty() ? 0 : static_cast<index_t>(4 * text.size() - 1) * scale;
  }
  /// Writes `text` with its top-left corner at (x, y), each glyph pixel a scale x scale square
  /// (glyphs 3 x 5, one column apart), clipped.
  void text(index_t x, index_t y, std::string_view text, index_t scale, Rgb c) {
    for (const char ch : text) {
      each_glyph_pixel(ch, [&](index_t r, index_t col) {
        fill_rect(x + col * scale, y + r * scale, x + (col + 1) * scale, y + (r + 1) * scale, c);
      });
      x += 4 * scale;
    }
  }
  /// Writes `text` turned a quarter left (reading upwards), its first glyph's bottom-left corner
  /// at (x, y): a column label whose width is text_width() pixels upwards from y.
  void text_up(index_t x, index_t y, std::string_view text, index_t scale, Rgb c) {
    for (const char ch : text) {
      each_glyph_pixel(ch, [&](index_t r, index_t col) {
        fill_rect(x + r * scale, y - (col + 1) * scale, x + (r + 1) * scale, y - col * scale, c);
      });
      y -= 4 * scale;
    }
  }
  /// A line of width 1 (DDA), clipped.
  void line(double xa, double ya, double xb, double yb, Rgb c) {
    const double steps = std::max({std::abs(xb - xa), std::abs(yb - ya), 1.0});
    for (double s = 0.0; s <= steps; s += 1.0) {
      const double t = s / steps;
      set(static_cast<index_t>(std::lround(xa + t * (xb - xa))), static_cast<index_t>(std::lround(ya + t * (yb - ya))), c);
    }
  }

 private:
  /// Calls f(row, column) for each set pixel of a glyph.
  template <class F>
  static void each_glyph_pixel(char ch, F&& f) {
    const auto g = detail::glyph(ch);
    for (index_t r = 0; r < 5; ++r)
      for (index_t col = 0; col < 3; ++col)
        if ((g[static_cast<std::size_t>(r)] >> (2 - col)) & 1) f(r, col);
  }
  index_t width_, height_;
  std::vector<std::uint8_t> pixels_;
};

/// Top view (looking down z, north up) of a cloud coloured by class: each pixel shows the colour of
/// its highest point, brightened with height over the cloud's z range so roofs, tree crowns and the
/// ground read apart. The longer side spans `max_side` pixels. Scans are sparse at that scale (scan
/// lines centimetres apart), so each point covers a square of `splat` pixels around it; -1 picks
/// the radius from the mean point spacing, sqrt(bbox area / points). Uncovered pixels stay white.
/// `metres_per_pixel`, when given, receives the side of a pixel in the cloud's units (metres).
DVS_INLINE RasterImage render_top_view(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                       std::span<const Rgb> colours, index_t max_side = 1200, index_t splat = -1,
                                       double* metres_per_pixel = nullptr);
#if DVS_BODIES
DVS_INLINE RasterImage render_top_view(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                       std::span<const Rgb> colours, index_t max_side, index_t splat,
                                       double* metres_per_pixel) {
  if (cloud.empty()) fail("render_top_view", "the cloud has no point");
  if (static_cast<index_t>(classes.size()) != cloud.size())
    fail("render_top_view", std::to_string(classes.size()) + " classes for " + std::to_string(cloud.size()) + " points");
  double x0 = cloud.x[0], x1 = x0, y0 = cloud.y[0], y1 = y0, z0 = cloud.z[0], z1 = z0;
  for (index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    x0 = std::min(x0, cloud.x[k]), x1 = std::max(x1, cloud.x[k]);
    y0 = std::min(y0, cloud.y[k]), y1 = std::max(y1, cloud.y[k]);
    z0 = std::min(z0, cloud.z[k]), z1 = std::max(z1, cloud.z[k]);
  }
  const double extent = std::max({x1 - x0, y1 - y0, 1e-6});
  const double pixel = extent / static_cast<double>(max_side - 1);
  if (metres_per_pixel != nullptr) *metres_per_pixel = pixel;
  const auto w = static_cast<index_t>(std::floor((x1 - x0) / pixel)) + 1;
  const auto h = static_cast<index_t>(std::floor((y1 - y0) / pixel)) + 1;
  if (splat < 0) {
    const double spacing = std::sqrt(std::max(x1 - x0, pixel) * std::max(y1 - y0, pixel) / static_cast<double>(cloud.size()));
    splat = std::min<index_t>(16, static_cast<index_t>(std::ceil(spacing / pixel)));
  }
  RasterImage image(w, h);
  std::vector<double> top(static_cast<std::size_t>(w * h), -std::numeric_limits<double>::infinity());
  std::vector<index_t> owner(static_cast<std::size_t>(w * h), -1);
  for (index_t i = 0; i < cloud.size(); ++i) {
    const auto k = static_cast<std::size_t>(i);
    const auto cx = static_cast<index_t>((cloud.x[k] - x0) / pixel);
    const auto cy = h - 1 - static_cast<index_t>((cloud.y[k] - y0) / pixel);
    for (index_t py = std::max<index_t>(0, cy - splat); py <= std::min(h - 1, cy + splat); ++py)
      for (index_t px = std::max<index_t>(0, cx - splat); px <= std::min(w - 1, cx + splat); ++px) {
        const auto p = static_cast<std::size_t>(py * w + px);
        if (cloud.z[k] > top[p]) top[p] = cloud.z[k], owner[p] = i;
      }
  }
  const double zr = std::max(z1 - z0, 1e-6);
  for (index_t p = 0; p < w * h; ++p) {
    const index_t i = owner[static_cast<std::size_t>(p)];
    if (i < 0) continue;
    const std::int32_t c = classes[static_cast<std::size_t>(i)];
    Rgb colour = c >= 0 && static_cast<std::size_t>(c) < colours.size() ? colours[static_cast<std::size_t>(c)] : Rgb{0, 0, 0};
    const double shade = 0.6 + 0.4 * (top[static_cast<std::size_t>(p)] - z0) / zr;  // higher = brighter
    for (auto& v : colour) v = static_cast<std::uint8_t>(std::min(255.0, v * shade));
    image.set(p % w, p / w, colour);
  }
  return image;
}
#endif  // DVS_BODIES


/// Where render_classified_top_view puts its legend and scale bar (the tests read them back).
struct TopViewLayout {
  static constexpr index_t margin = 12;       ///< between the map and the legend, and around both
  static constexpr index_t scale = 2;         ///< text: glyphs of 6 x 10 pixels
  static constexpr index_t row = 18;          ///< legend rows, one per class, from y = margin
  static constexpr index_t swatch = 12;       ///< colour square at the row's left
  static constexpr index_t text_gap = 8;      ///< swatch to name
  static constexpr index_t band = 44;         ///< white band under the map for the scale bar
  static constexpr index_t bar_thickness = 4; ///< the bar's rows start at map height + margin
};

/// The round length (1, 2 or 5 times a power of ten, in metres) that is at most a quarter of
/// `width_m`: a scale bar long enough to read, short enough to leave the map visible.
DVS_INLINE double scale_bar_metres(double width_m);
#if DVS_BODIES
DVS_INLINE double scale_bar_metres(double width_m) {
  const double target = std::max(width_m / 4.0, 1e-6);
  double power = std::pow(10.0, std::floor(std::log10(target)));
  double best = power;
  for (const double m : {1.0, 2.0, 5.0, 10.0})
    if (m * power <= target * (1.0 + 1e-9)) best = m * power;
  return best;
}
#endif  // DVS_BODIES

/// The text of a length in metres: "20 M", "0.5 M" (the font has capitals only).
inline std::string metres_text(double metres) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%g M", metres);
  return buffer;
}

/// render_top_view with a key: right of the map one row per class (its colour, its name, its
/// share of the points in %, one decimal), and under it a scale bar of a round length in metres
/// (scale_bar_metres of the map width) with its length written beside it. `names` may be shorter
/// than `colours` (the rest are named class_N). See TopViewLayout for where each part goes.
DVS_INLINE RasterImage render_classified_top_view(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                                  std::span<const Rgb> colours, std::span<const std::string> names = {},
                                                  index_t max_side = 1200);
#if DVS_BODIES
DVS_INLINE RasterImage render_classified_top_view(const PointCloud& cloud, std::span<const std::int32_t> classes,
                                                  std::span<const Rgb> colours, std::span<const std::string> names,
                                                  index_t max_side) {
  using L = TopViewLayout;
  double pixel = 0.0;
  const RasterImage map = render_top_view(cloud, classes, colours, max_side, -1, &pixel);
  std::vector<std::size_t> counts(colours.size(), 0);
  for (const std::int32_t c : classes)
    if (c >= 0 && static_cast<std::size_t>(c) < counts.size()) ++counts[static_cast<std::size_t>(c)];
  std::vector<std::string> lines;
  index_t text_w = 0;
  for (std::size_t c = 0; c < colours.size(); ++c) {
    char share[32];
    std::snprintf(share, sizeof(share), " %.1f%%", 100.0 * static_cast<double>(counts[c]) / static_cast<double>(classes.size()));
    lines.push_back((c < names.size() ? names[c] : "class_" + std::to_string(c)) + share);
    text_w = std::max(text_w, RasterImage::text_width(lines.back(), L::scale));
  }
  const index_t legend_x = map.width() + L::margin;
  const index_t width = legend_x + L::swatch + L::text_gap + text_w + L::margin;
  const index_t height = std::max(map.height() + L::band, L::margin + L::row * static_cast<index_t>(colours.size()) + L::margin);
  RasterImage image(width, height);
  for (index_t y = 0; y < map.height(); ++y)
    for (index_t x = 0; x < map.width(); ++x) image.set(x, y, map.at(x, y));
  const Rgb black{0, 0, 0};
  for (std::size_t c = 0; c < colours.size(); ++c) {
    const index_t y = L::margin + L::row * static_cast<index_t>(c);
    image.fill_rect(legend_x, y, legend_x + L::swatch, y + L::swatch, colours[c]);
    image.text(legend_x + L::swatch + L::text_gap, y + 1, lines[c], L::scale, black);
  }
  const double metres = scale_bar_metres(static_cast<double>(map.width()) * pixel);
  const auto bar = static_cast<index_t>(std::lround(metres / pixel));
  const index_t bar_y = map.height() + L::margin;
  image.fill_rect(L::margin, bar_y, L::margin + bar, bar_y + L::bar_thickness, black);
  image.fill_rect(L::margin, bar_y - 4, L::margin + 1, bar_y + L::bar_thickness + 4, black);  // end ticks
  image.fill_rect(L::margin + bar - 1, bar_y - 4, L::margin + bar, bar_y + L::bar_thickness + 4, black);
  image.text(L::margin + bar + L::text_gap, bar_y - 3, metres_text(metres), L::scale, black);
  return image;
}
#endif  // DVS_BODIES

/// The row-normalised confusion matrix as a heat map (white 0 -> dark blue 1), one square of
/// `cell` pixels per (true row, predicted column), with a strip of each class colour on the left
/// and top edges; with `names`, each row is named left of its strip and each column above its
/// strip (written upwards), and the corner says which is which.
DVS_INLINE RasterImage render_confusion(const ConfusionMatrix& cm, std::span<const Rgb> colours, index_t cell = 40,
                                        std::span<const std::string> names = {});
#if DVS_BODIES
DVS_INLINE RasterImage render_confusion(const ConfusionMatrix& cm, std::span<const Rgb> colours, index_t cell,
                                        std::span<const std::string> names) {
  const index_t n = cm.num_classes();
  const index_t strip = cell / 4, gap = 6, scale = 2;
  const auto name = [&](index_t c) {
    return static_cast<std::size_t>(c) < names.size() ? names[static_cast<std::size_t>(c)] : "class_" + std::to_string(c);
  };
  index_t label = 0;  // the band for the names, left and top
  if (!names.empty()) {
    label = RasterImage::text_width("PRED", 1) + 2 * gap;
    for (index_t c = 0; c < n; ++c) label = std::max(label, RasterImage::text_width(name(c), scale) + 2 * gap);
  }
  const index_t origin = label + strip;
  RasterImage image(origin + n * cell + 1, origin + n * cell + 1);
  const Rgb black{0, 0, 0};
  if (!names.empty()) {
    image.text(gap, gap, "TRUE", 1, black);
    image.text(gap, gap + 7, "ROWS", 1, black);
    image.text(gap, gap + 17, "PRED", 1, black);
    image.text(gap, gap + 24, "COLS", 1, black);
  }
  for (index_t t = 0; t < n; ++t) {
    const double support = static_cast<double>(cm.support(t));
    const Rgb c = static_cast<std::size_t>(t) < colours.size() ? colours[static_cast<std::size_t>(t)] : Rgb{0, 0, 0};
    image.fill_rect(label, origin + t * cell, origin, origin + (t + 1) * cell, c);
    image.fill_rect(origin + t * cell, label, origin + (t + 1) * cell, origin, c);
    if (!names.empty()) {
      const std::string text = name(t);
      const index_t middle = origin + t * cell + cell / 2 - 5 * scale / 2;
      image.text(label - gap - RasterImage::text_width(text, scale), middle, text, scale, black);
      image.text_up(middle, label - gap, text, scale, black);
    }
    for (index_t p = 0; p < n; ++p) {
      const double f = support > 0 ? static_cast<double>(cm.count(t, p)) / support : 0.0;
      const Rgb v{static_cast<std::uint8_t>(255 - f * 230), static_cast<std::uint8_t>(255 - f * 200),
                  static_cast<std::uint8_t>(255 - f * 100)};
      image.fill_rect(origin + p * cell + 1, origin + t * cell + 1, origin + (p + 1) * cell, origin + (t + 1) * cell, v);
    }
  }
  return image;
}
#endif  // DVS_BODIES

/// One line of render_curves: a name for the legend and a value per epoch (NaN: gap).
struct Curve {
  std::string name;
  std::vector<double> values;
};

/// Line colours of render_curves, in order (the first is render_curve's blue).
inline Rgb curve_colour(std::size_t k) {
  constexpr Rgb colours[] = {{31, 119, 180}, {255, 127, 14}, {44, 160, 44},  {214, 39, 40},  {148, 103, 189},
                             {140, 86, 75},  {227, 119, 194}, {127, 127, 127}, {188, 189, 34}, {23, 190, 207}};
  return colours[k % std::size(colours)];
}

/// A line chart of several curves against epochs 1..N (N the longest) on a [0, 1] vertical axis
/// with grid lines at tenths, numbered 0.0, 0.2 .. 1.0, the epochs numbered below, "epoch" under
/// the x axis and an optional `title` above; curve k in curve_colour(k). When any curve has a
/// name, a legend in the top-right corner of the plot shows each name beside its colour.
DVS_INLINE RasterImage render_curves(std::span<const Curve> curves, index_t width = 640, index_t height = 400,
                                     std::string_view title = {});
#if DVS_BODIES
DVS_INLINE RasterImage render_curves(std::span<const Curve> curves, index_t width, index_t height,
                                     std::string_view title) {
  std::size_t longest = 0;
  for (const auto& c : curves) longest = std::max(longest, c.values.size());
  if (longest == 0) fail("render_curves", "no value to plot");
  RasterImage image(width, height);
  const index_t left = 40, right = 20, top = 24, bottom = 40, scale = 2;
  const double pw = static_cast<double>(width - left - right), ph = static_cast<double>(height - top - bottom);
  const Rgb black{0, 0, 0};
  for (int g = 0; g <= 10; ++g) {
    const double y = static_cast<double>(top) + ph * (1.0 - g / 10.0);
    image.line(static_cast<double>(left), y, static_cast<double>(width - right), y, g == 0 ? black : Rgb{225, 225, 225});
    if (g % 2 == 0) {  // y axis: 0.0, 0.2 .. 1.0, right-aligned left of the axis, centred on the line
      const char label[4] = {static_cast<char>('0' + g / 10), '.', static_cast<char>('0' + g % 10), '\0'};
      image.text(left - 6 - RasterImage::text_width(label, scale), static_cast<index_t>(std::lround(y)) - 5, label, scale, black);
    }
  }
  image.line(static_cast<double>(left), static_cast<double>(top), static_cast<double>(left), static_cast<double>(top) + ph, black);
  const auto n = static_cast<double>(longest);
  const auto px = [&](std::size_t i) { return static_cast<double>(left) + (n > 1 ? pw * static_cast<double>(i) / (n - 1) : pw / 2); };
  const auto py = [&](double v) { return static_cast<double>(top) + ph * (1.0 - std::clamp(v, 0.0, 1.0)); };
  // x axis: the epoch (1-based) under its point, every k-th so that at most ~12 labels show.
  const std::size_t every = std::max<std::size_t>(1, (longest + 11) / 12);
  const auto axis_y = static_cast<index_t>(std::lround(static_cast<double>(top) + ph));
  for (std::size_t i = 0; i < longest; i += every) {
    const std::string label = std::to_string(i + 1);
    const auto cx = static_cast<index_t>(std::lround(px(i)));
    image.line(static_cast<double>(cx), static_cast<double>(axis_y), static_cast<double>(cx), static_cast<double>(axis_y + 3), black);
    image.text(cx - RasterImage::text_width(label, scale) / 2, axis_y + 6, label, scale, black);
  }
  const std::string_view x_label = "epoch";
  image.text(left + static_cast<index_t>(pw) / 2 - RasterImage::text_width(x_label, scale) / 2, axis_y + 22, x_label, scale, black);
  if (!title.empty()) image.text(left, 6, title, scale, black);
  for (std::size_t k = 0; k < curves.size(); ++k) {
    const auto& values = curves[k].values;
    const Rgb colour = curve_colour(k);
    for (std::size_t i = 0; i < values.size(); ++i) {
      if (std::isnan(values[i])) continue;
      if (i > 0 && !std::isnan(values[i - 1])) image.line(px(i - 1), py(values[i - 1]), px(i), py(values[i]), colour);
      const auto cx = static_cast<index_t>(std::lround(px(i))), cy = static_cast<index_t>(std::lround(py(values[i])));
      image.fill_rect(cx - 2, cy - 2, cx + 3, cy + 3, colour);
    }
  }
  const bool named = std::any_of(curves.begin(), curves.end(), [](const Curve& c) { return !c.name.empty(); });
  if (named) {  // legend: a framed white box, one row (a bar of the colour, the name) per curve
    index_t text_w = 0;
    for (const auto& c : curves) text_w = std::max(text_w, RasterImage::text_width(c.name, scale));
    const index_t row = 16, box_w = 6 + 16 + 6 + text_w + 6, box_h = 6 + row * static_cast<index_t>(curves.size());
    const index_t bx = width - right - box_w - 4, by = top + 4;
    image.fill_rect(bx, by, bx + box_w, by + box_h, {255, 255, 255});
    for (index_t x = bx; x < bx + box_w; ++x) image.set(x, by, black), image.set(x, by + box_h - 1, black);
    for (index_t y = by; y < by + box_h; ++y) image.set(bx, y, black), image.set(bx + box_w - 1, y, black);
    for (std::size_t k = 0; k < curves.size(); ++k) {
      const index_t y = by + 6 + row * static_cast<index_t>(k);
      image.fill_rect(bx + 6, y + 3, bx + 22, y + 7, curve_colour(k));
      image.text(bx + 28, y, curves[k].name, scale, black);
    }
  }
  return image;
}
#endif  // DVS_BODIES

/// render_curves of one unnamed curve (no legend); for validation mIoU per epoch.
inline RasterImage render_curve(std::span<const double> values, index_t width = 640, index_t height = 400,
                                std::string_view title = {}) {
  if (values.empty()) fail("render_curve", "no value to plot");
  const Curve curve{std::string(), std::vector<double>(values.begin(), values.end())};
  return render_curves(std::span<const Curve>(&curve, 1), width, height, title);
}

}  // namespace dvs
