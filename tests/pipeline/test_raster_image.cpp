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
