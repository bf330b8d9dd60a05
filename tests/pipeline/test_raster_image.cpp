#include <doctest/doctest.h>

#include <cmath>
#include <vector>

#include "dvs/pipeline/cloud_summary.hpp"
#include "dvs/pipeline/raster_image.hpp"

TEST_CASE("render_top_view shows each pixel's highest point in its class colour, north up") {
  dvs::PointCloud cloud;
  cloud.push_back(0.0, 0.0, 0.0);   // south-west, ground
  cloud.push_back(10.0, 10.0, 0.0); // north-east, ground
  cloud.push_back(10.0, 10.0, 5.0); // north-east, above: wins the pixel
  const std::vector<std::int32_t> classes{0, 0, 1};
  const std::vector<dvs::Rgb> colours{{200, 100, 50}, {0, 250, 0}};
  const dvs::RasterImage image = dvs::render_top_view(cloud, classes, colours, 11, 0);
  CHECK(image.width() == 11);
  CHECK(image.height() == 11);
  const dvs::Rgb sw = image.at(0, 10), ne = image.at(10, 0);
  CHECK(sw == dvs::Rgb{120, 60, 30});  // lowest point: 0.6 of its colour
  CHECK(ne == dvs::Rgb{0, 250, 0});    // highest: full colour
  CHECK(image.at(5, 5) == dvs::Rgb{255, 255, 255});
  // Splatting: with a radius of 2 pixels the point at (0, 0) also colours its neighbours.
  const dvs::RasterImage splatted = dvs::render_top_view(cloud, classes, colours, 11, 2);
  CHECK(splatted.at(2, 8) == sw);
  CHECK(splatted.at(3, 8) == dvs::Rgb{255, 255, 255});
  CHECK_THROWS_AS(dvs::render_top_view(cloud, std::vector<std::int32_t>{0}, colours), dvs::error);
}

TEST_CASE("render_confusion darkens with the row-normalised count; render_curve plots values") {
  dvs::ConfusionMatrix cm(2);
  for (int i = 0; i < 4; ++i) cm.add(0, 0);
  cm.add(1, 0);
  cm.add(1, 1);
  const std::vector<dvs::Rgb> colours{{255, 0, 0}, {0, 0, 255}};
  const dvs::RasterImage image = dvs::render_confusion(cm, colours, 20);
  const dvs::index_t s = 5;  // colour strip
  CHECK(image.at(s + 10, s + 10)[0] < image.at(s + 30, s + 30)[0]);  // (0,0) = 1.0 darker than (1,1) = 0.5
  CHECK(image.at(s + 30, s + 10) == dvs::Rgb{255, 255, 255});         // (0,1) = 0
  CHECK(image.at(2, s + 10) == dvs::Rgb{255, 0, 0});                  // row strip: class 0's colour
  const std::vector<double> values{0.1, std::nan(""), 0.9};
  const dvs::RasterImage curve = dvs::render_curve(values, 100, 100);
  CHECK(curve.width() == 100);
  // Plot area x 40..80, y 24..60 (value 1 at the top): 0.1 is a marker at (40, 56), 0.9 one at
  // (80, 28), and the NaN between them leaves a gap, not a line through x = 60.
  const dvs::Rgb blue = dvs::curve_colour(0);
  const auto rows_of_curve = [&](dvs::index_t x) {
    std::vector<dvs::index_t> rows;
    for (dvs::index_t y = 0; y < curve.height(); ++y)
      if (curve.at(x, y) == blue) rows.push_back(y);
    return rows;
  };
  CHECK(rows_of_curve(40) == std::vector<dvs::index_t>{54, 55, 56, 57, 58});
  CHECK(rows_of_curve(80) == std::vector<dvs::index_t>{26, 27, 28, 29, 30});
  CHECK(rows_of_curve(60).empty());
  CHECK_THROWS_AS(dvs::render_curve(std::vector<double>{}), dvs::error);
}

TEST_CASE("RasterImage::text draws 3 x 5 glyphs; render_curve numbers its axes and shows the title") {
  dvs::RasterImage image(16, 8);
  image.text(1, 1, "1", 1, {0, 0, 0});
  // '1' is rows 010 110 010 010 111.
  const char* expect[5] = {".#.", "##.", ".#.", ".#.", "###"};
  for (int r = 0; r < 5; ++r)
    for (int c = 0; c < 3; ++c) {
      CAPTURE(r);
      CAPTURE(c);
      CHECK((image.at(1 + c, 1 + r) == dvs::Rgb{0, 0, 0}) == (expect[r][c] == '#'));
    }
  CHECK(image.at(0, 0) == dvs::Rgb{255, 255, 255});
  CHECK(dvs::RasterImage::text_width("0.5", 2) == 22);
  dvs::RasterImage blank(16, 8);
  blank.text(1, 1, "a a", 1, {0, 0, 0});  // lower case as capitals, a space as a blank
  CHECK(blank.at(2, 1) == dvs::Rgb{0, 0, 0});
  CHECK(blank.at(6, 1) == dvs::Rgb{255, 255, 255});

  const auto dark_in = [](const dvs::RasterImage& im, dvs::index_t x0, dvs::index_t y0, dvs::index_t x1, dvs::index_t y1) {
    int n = 0;
    for (dvs::index_t y = y0; y < y1; ++y)
      for (dvs::index_t x = x0; x < x1; ++x) n += im.at(x, y) == dvs::Rgb{0, 0, 0} ? 1 : 0;
    return n;
  };
  const std::vector<double> values{0.2, 0.5, 0.7};
  const dvs::RasterImage plain = dvs::render_curve(values, 300, 200);
  const dvs::RasterImage titled = dvs::render_curve(values, 300, 200, "val_miou");
  CHECK(dark_in(plain, 0, 0, 300, 17) == 0);   // no title band without a title
  CHECK(dark_in(titled, 0, 0, 300, 17) > 20);  // the title's glyphs
  CHECK(dark_in(plain, 0, 20, 34, 170) > 40);  // y-axis numbers left of the axis
  CHECK(dark_in(plain, 40, 166, 300, 200) > 40);  // epoch numbers and "epoch" under it
}

TEST_CASE("describe_cloud lists points, bbox, attributes and the label histogram") {
  dvs::PointCloud cloud;
  cloud.push_back(512345.5, 2.0, 3.0);
  cloud.push_back(512340.0, 4.0, 5.0);
  cloud.labels = {7, 7};
  cloud.set_attribute("intensity", {1.0f, 9.0f});
  const std::string text = dvs::describe_cloud(cloud, "a.csv");
  CHECK(text.find("points:     2\n") != std::string::npos);
  CHECK(text.find("512340.000000 .. 512345.500000") != std::string::npos);
  CHECK(text.find("intensity") != std::string::npos);
  CHECK(text.find("labels:     1 distinct\n") != std::string::npos);
  CHECK(text.find(" 7            2  100.00%") != std::string::npos);
}

namespace {

/// Whether `image` shows exactly `text` (drawn black at scale 2) in the box of text() at (x, y):
/// the same pixels dark as a blank picture with only that text.
bool shows_text(const dvs::RasterImage& image, dvs::index_t x, dvs::index_t y, const std::string& text) {
  dvs::RasterImage expect(image.width(), image.height());
  expect.text(x, y, text, 2, {0, 0, 0});
  int dark = 0;
  for (dvs::index_t py = y; py < y + 10; ++py)
    for (dvs::index_t px = x; px < x + dvs::RasterImage::text_width(text, 2); ++px) {
      const bool want = expect.at(px, py) == dvs::Rgb{0, 0, 0};
      if (want != (image.at(px, py) == dvs::Rgb{0, 0, 0})) return false;
      dark += want ? 1 : 0;
    }
  return dark > 0;
}

int pixels_of(const dvs::RasterImage& im, dvs::Rgb colour, dvs::index_t x0, dvs::index_t y0, dvs::index_t x1, dvs::index_t y1) {
  int n = 0;
  for (dvs::index_t y = y0; y < y1; ++y)
    for (dvs::index_t x = x0; x < x1; ++x) n += im.at(x, y) == colour ? 1 : 0;
  return n;
}

}  // namespace

TEST_CASE("scale_bar_metres picks 1, 2 or 5 times a power of ten, at most a quarter of the width") {
  CHECK(dvs::scale_bar_metres(100.25) == 20.0);
  CHECK(dvs::scale_bar_metres(4.0) == 1.0);
  CHECK(dvs::scale_bar_metres(7.0) == 1.0);
  CHECK(dvs::scale_bar_metres(2000.0) == 500.0);
  CHECK(dvs::scale_bar_metres(0.3) == doctest::Approx(0.05));
  CHECK(dvs::metres_text(20.0) == "20 M");
  CHECK(dvs::metres_text(0.5) == "0.5 M");
}

TEST_CASE("render_classified_top_view: a legend of colour, name and share, and a scale bar as long as its metres") {
  // A 100 m x 20 m grid of points 1 m apart: x < 25 ground (25 of 101 columns: 24.8%), the rest building.
  dvs::PointCloud cloud;
  std::vector<std::int32_t> classes;
  for (int x = 0; x <= 100; ++x)
    for (int y = 0; y <= 20; ++y) {
      cloud.push_back(x, y, 0.0);
      classes.push_back(x < 25 ? 0 : 1);
    }
  const std::vector<dvs::Rgb> colours{{200, 100, 50}, {0, 250, 0}, {10, 20, 200}};
  const std::vector<std::string> names{"ground", "building"};  // the third class unnamed, no point
  const dvs::RasterImage image = dvs::render_classified_top_view(cloud, classes, colours, names, 401);
  using L = dvs::TopViewLayout;
  // The map: 401 x 81 pixels of 0.25 m, as render_top_view draws it.
  const dvs::RasterImage map = dvs::render_top_view(cloud, classes, colours, 401);
  REQUIRE(map.width() == 401);
  REQUIRE(map.height() == 81);
  CHECK(image.at(10, 40) == map.at(10, 40));
  CHECK(image.at(300, 40) == map.at(300, 40));
  // Legend rows: swatch in the class colour, then the name and the share.
  const dvs::index_t lx = 401 + L::margin, tx = lx + L::swatch + L::text_gap;
  for (std::size_t c = 0; c < 3; ++c) {
    CAPTURE(c);
    const dvs::index_t y = L::margin + L::row * static_cast<dvs::index_t>(c);
    CHECK(pixels_of(image, colours[c], lx, y, lx + L::swatch, y + L::swatch) == L::swatch * L::swatch);
  }
  CHECK(shows_text(image, tx, L::margin + 1, "GROUND 24.8%"));
  CHECK(shows_text(image, tx, L::margin + L::row + 1, "BUILDING 75.2%"));
  CHECK(shows_text(image, tx, L::margin + 2 * L::row + 1, "CLASS_2 0.0%"));
  CHECK(image.width() == tx + dvs::RasterImage::text_width("BUILDING 75.2%", 2) + L::margin);
  // Scale bar: a quarter of 100 m rounds to 20 m = 80 pixels of 0.25 m, labelled "20 M".
  const dvs::index_t bar_y = 81 + L::margin;
  dvs::index_t run = 0;
  while (image.at(L::margin + run, bar_y + 1) == dvs::Rgb{0, 0, 0}) ++run;
  CHECK(run == 80);
  CHECK(image.at(L::margin - 1, bar_y + 1) == dvs::Rgb{255, 255, 255});
  CHECK(shows_text(image, L::margin + 80 + L::text_gap, bar_y - 3, "20 M"));
  CHECK(image.height() == 81 + L::band);
}

TEST_CASE("render_confusion names its rows and columns") {
  dvs::ConfusionMatrix cm(2);
  cm.add(0, 0);
  cm.add(1, 0);
  cm.add(1, 1);
  const std::vector<dvs::Rgb> colours{{255, 0, 0}, {0, 0, 255}};
  const std::vector<std::string> names{"ground", "car"};
  const dvs::RasterImage image = dvs::render_confusion(cm, colours, 20, names);
  const dvs::index_t label = dvs::RasterImage::text_width("ground", 2) + 12, origin = label + 5;
  CHECK(image.width() == origin + 2 * 20 + 1);
  CHECK(image.at(label + 2, origin + 10) == dvs::Rgb{255, 0, 0});    // row strip of class 0
  CHECK(image.at(origin + 30, label + 2) == dvs::Rgb{0, 0, 255});    // column strip of class 1
  CHECK(image.at(origin + 10, origin + 10)[0] < image.at(origin + 30, origin + 30)[0]);  // 1.0 vs 0.5
  // Row names right-aligned before the strips, centred on their rows.
  CHECK(shows_text(image, label - 6 - dvs::RasterImage::text_width("ground", 2), origin + 5, "ground"));
  CHECK(shows_text(image, label - 6 - dvs::RasterImage::text_width("car", 2), origin + 20 + 5, "car"));
  // Column names written upwards above their strips: "car" fills column 1, not column 0.
  const int above_0 = pixels_of(image, {0, 0, 0}, origin, 0, origin + 20, label);
  const int above_1 = pixels_of(image, {0, 0, 0}, origin + 20, 0, origin + 40, label);
  dvs::RasterImage up(20, 40);
  up.text_up(5, 30, "car", 2, {0, 0, 0});
  CHECK(above_1 == pixels_of(up, {0, 0, 0}, 0, 0, 20, 40));
  CHECK(above_0 > above_1);  // "ground" has more ink than "car"
  // Without names the picture is the plain heat map with strips.
  CHECK(dvs::render_confusion(cm, colours, 20).width() == 5 + 2 * 20 + 1);
}

TEST_CASE("render_curves draws one colour per run and a legend naming each run") {
  const std::vector<dvs::Curve> runs{{"seed_1", {0.2, 0.5, 0.7}}, {"seed_2", {0.1, 0.3, 0.4, 0.6}}};
  const dvs::RasterImage image = dvs::render_curves(runs, 400, 300, "val_miou");
  for (std::size_t k = 0; k < 2; ++k) {
    CAPTURE(k);
    CHECK(pixels_of(image, dvs::curve_colour(k), 40, 24, 380, 260) > 50);
  }
  CHECK(dvs::curve_colour(0) != dvs::curve_colour(1));
  // The legend box in the top-right corner: each colour's bar and each name.
  const dvs::index_t box_w = 6 + 16 + 6 + dvs::RasterImage::text_width("seed_1", 2) + 6;
  const dvs::index_t bx = 400 - 20 - box_w - 4, by = 24 + 4;
  CHECK(pixels_of(image, dvs::curve_colour(0), bx + 6, by + 9, bx + 22, by + 13) == 64);
  CHECK(pixels_of(image, dvs::curve_colour(1), bx + 6, by + 25, bx + 22, by + 29) == 64);
  CHECK(shows_text(image, bx + 28, by + 6, "seed_1"));
  CHECK(shows_text(image, bx + 28, by + 22, "seed_2"));
  // One unnamed curve: the first colour only, no legend.
  const dvs::RasterImage single = dvs::render_curve(std::vector<double>{0.2, 0.5, 0.7}, 400, 300);
  CHECK(pixels_of(single, dvs::curve_colour(1), 0, 0, 400, 300) == 0);
  CHECK(pixels_of(single, {0, 0, 0}, bx + 28, by + 6, 380, by + 16) == 0);
  CHECK_THROWS_AS(dvs::render_curves(std::vector<dvs::Curve>{{"empty", {}}}), dvs::error);
}

TEST_CASE("the font has the characters of shares and names: % / ( ) + , = ' < > #") {
  for (const char ch : std::string("%/()+,='<>#")) {
    CAPTURE(ch);
    dvs::RasterImage image(5, 7);
    image.text(1, 1, std::string(1, ch), 1, {0, 0, 0});
    CHECK(pixels_of(image, {0, 0, 0}, 0, 0, 5, 7) > 0);
  }
}
