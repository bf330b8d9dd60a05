#include <doctest/doctest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "dvs/eval/confusion_matrix.hpp"
#include "support/temp_dir.hpp"

namespace {

// Hand-worked case (3 classes used, class 3 absent from truth and prediction):
//   truth 0 0 0 0 1 1 1 2 2 -1
//   pred  0 0 1 2 1 1 0 2 1  0   (the last point is ignored)
// counts (t,p): (0,0)=2 (0,1)=1 (0,2)=1 (1,0)=1 (1,1)=2 (2,1)=1 (2,2)=1
// support 4 3 2, predicted 3 4 2, tp 2 2 1
dvs::ConfusionMatrix worked() {
  dvs::ConfusionMatrix m(4);
  const std::vector<std::int32_t> truth{0, 0, 0, 0, 1, 1, 1, 2, 2, -1};
  const std::vector<std::int32_t> pred{0, 0, 1, 2, 1, 1, 0, 2, 1, 0};
  m.add(truth, pred);
  return m;
}

}  // namespace

TEST_CASE("ConfusionMatrix: counts and per-class metrics of a hand-worked case") {
  const auto m = worked();
  CHECK(m.total() == 9);
  CHECK(m.count(0, 0) == 2);
  CHECK(m.count(0, 2) == 1);
  CHECK(m.count(1, 0) == 1);
  CHECK(m.count(2, 1) == 1);
  CHECK(m.support(0) == 4);
  CHECK(m.predicted(1) == 4);
  CHECK(m.precision(0) == doctest::Approx(2.0 / 3.0));
  CHECK(m.precision(1) == doctest::Approx(0.5));
  CHECK(m.recall(0) == doctest::Approx(0.5));
  CHECK(m.recall(1) == doctest::Approx(2.0 / 3.0));
  CHECK(m.f1(0) == doctest::Approx(4.0 / 7.0));
  CHECK(m.f1(2) == doctest::Approx(0.5));
  CHECK(m.iou(0) == doctest::Approx(0.4));
  CHECK(m.iou(1) == doctest::Approx(0.4));
  CHECK(m.iou(2) == doctest::Approx(1.0 / 3.0));
  CHECK(m.overall_accuracy() == doctest::Approx(5.0 / 9.0));
  // Class 3 is absent: NaN metrics, left out of the means.
  CHECK(!m.present(3));
  CHECK(std::isnan(m.iou(3)));
  CHECK(m.num_present() == 3);
  CHECK(m.mean_iou() == doctest::Approx((0.4 + 0.4 + 1.0 / 3.0) / 3.0));
  CHECK(m.mean_f1() == doctest::Approx((4.0 / 7.0 + 4.0 / 7.0 + 0.5) / 3.0));
}

TEST_CASE("ConfusionMatrix: a class only predicted counts in the means with IoU 0") {
  dvs::ConfusionMatrix m(3);
  m.add(0, 0);
  m.add(0, 1);  // class 1 never true, predicted once
  CHECK(m.present(1));
  CHECK(m.recall(1) == 0.0);
  CHECK(m.precision(1) == 0.0);
  CHECK(m.iou(1) == 0.0);
  CHECK(m.iou(0) == doctest::Approx(0.5));
  CHECK(m.mean_iou() == doctest::Approx(0.25));
  CHECK(!m.present(2));
  dvs::ConfusionMatrix empty(2);
  CHECK(std::isnan(empty.overall_accuracy()));
  CHECK(std::isnan(empty.mean_iou()));
  // merge adds counts
  dvs::ConfusionMatrix other(3);
  other.add(2, 2);
  m.merge(other);
  CHECK(m.total() == 3);
  CHECK(m.iou(2) == 1.0);
  CHECK_THROWS_AS(m.merge(empty), dvs::error);
  CHECK_THROWS_AS(m.add(0, -1), dvs::error);
  CHECK_THROWS_AS(m.add(3, 0), dvs::error);
  CHECK_THROWS_AS(m.add(std::vector<std::int32_t>{0}, std::vector<std::int32_t>{}), dvs::error);
  CHECK_THROWS_AS(dvs::ConfusionMatrix(0), dvs::error);
}

TEST_CASE("ConfusionMatrix: aligned table, CSV and JSON carry the same numbers") {
  const auto m = worked();
  const std::vector<std::string> names{"ground", "building", "pole", "car"};
  const std::string table = m.table(names);
  std::istringstream lines(table);
  std::string line;
  std::vector<std::string> rows;
  while (std::getline(lines, line)) rows.push_back(line);
  REQUIRE(rows.size() == 6);  // header, 4 classes, summary
  for (int r = 1; r <= 4; ++r) CHECK(rows[static_cast<std::size_t>(r)].size() == rows[0].size());
  CHECK(rows[1].find("ground") == 0);
  CHECK(rows[1].find("0.4000") != std::string::npos);
  CHECK(rows[4].find(" -") != std::string::npos);
  CHECK(rows[5].find("OA 0.5556") != std::string::npos);
  CHECK(rows[5].find("mIoU 0.3778") != std::string::npos);

  const std::string csv = m.to_csv(names);
  CHECK(csv.find("class,name,support,predicted,precision,recall,f1,iou\n") == 0);
  CHECK(csv.find("0,ground,4,3,0.666667,0.500000,0.571429,0.400000\n") != std::string::npos);
  CHECK(csv.find("3,car,0,0,,,,\n") != std::string::npos);
  CHECK(csv.find(",mean_iou,,,,,,0.377778\n") != std::string::npos);

  const auto j = m.to_json(names);
  CHECK(j["total"] == 9);
  CHECK(j["mean_iou"].get<double>() == doctest::Approx(m.mean_iou()));
  CHECK(j["classes"][2]["name"] == "pole");
  CHECK(j["classes"][2]["iou"].get<double>() == doctest::Approx(1.0 / 3.0));
  CHECK(j["classes"][3]["iou"].is_null());
  CHECK(j["classes"][3]["present"] == false);
  CHECK(j["matrix"][0][2] == 1);
  CHECK(j["matrix"][1][0] == 1);

  const dvs::test::TempDir dir("metrics");
  m.write_json(dir.file("metrics.json"), names);
  m.write_csv(dir.file("metrics.csv"), names);
  std::ifstream jin(dir.file("metrics.json"));
  const auto back = nlohmann::json::parse(jin);
  CHECK(back == j);
  std::ifstream cin(dir.file("metrics.csv"));
  std::stringstream csv_back;
  csv_back << cin.rdbuf();
  CHECK(csv_back.str() == csv);
  CHECK_THROWS_AS(m.write_csv("/nonexistent/dir/m.csv"), dvs::error);
  // Without names classes are numbered.
  CHECK(m.to_csv().find("\n2,2,2,2,") != std::string::npos);
}

TEST_CASE("ConfusionMatrix: a point added several times counts as that many points") {
  dvs::ConfusionMatrix once(3), times(3);
  const std::int32_t pairs[][3] = {{0, 0, 4}, {1, 2, 3}, {2, 2, 1}, {1, 1, 0}, {-1, 2, 5}};
  for (const auto& p : pairs) {
    times.add(p[0], p[1], p[2]);
    for (int k = 0; k < p[2]; ++k) once.add(p[0], p[1]);
  }
  for (dvs::index_t t = 0; t < 3; ++t)
    for (dvs::index_t p = 0; p < 3; ++p) CHECK(times.count(t, p) == once.count(t, p));
  CHECK(times.total() == 8);
  CHECK(times.mean_iou() == once.mean_iou());
  CHECK_THROWS_AS(times.add(0, 0, -1), dvs::error);
}
