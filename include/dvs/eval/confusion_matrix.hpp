#pragma once
/// \file
/// ConfusionMatrix: counts of (true class, predicted class) over labelled points, and the metrics
/// derived from it: per-class precision, recall, F1 and IoU, overall accuracy, mean IoU, mean F1.
///
/// Points whose truth is -1 (ignored by the class map) are skipped; a prediction must be a class.
/// A class is *present* when it occurs in the truth or in the predictions. An absent class has no
/// meaningful metric: its per-class values are NaN (null in JSON, empty in CSV) and it is left out
/// of the means. For a present class a zero denominator gives 0 (e.g. precision of a class never
/// predicted), since the class was there to be found and was not.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"

namespace dvs {

class ConfusionMatrix {
 public:
  explicit ConfusionMatrix(index_t num_classes) : num_classes_(num_classes) {
    if (num_classes <= 0) fail("ConfusionMatrix", "num_classes must be positive");
    counts_.assign(static_cast<std::size_t>(num_classes * num_classes), 0);
  }

  index_t num_classes() const { return num_classes_; }

  /// Adds one point. Truth -1 is skipped; other values outside 0..Nc-1 throw dvs::error.
  void add(std::int32_t truth, std::int32_t predicted) {
    if (truth == -1) return;
    if (truth < 0 || truth >= num_classes_ || predicted < 0 || predicted >= num_classes_)
      fail("ConfusionMatrix::add", "truth " + std::to_string(truth) + " / prediction " + std::to_string(predicted) +
                                       " outside 0.." + std::to_string(num_classes_ - 1));
    ++counts_[static_cast<std::size_t>(truth * num_classes_ + predicted)];
  }
  /// Adds `times` points of one (truth, prediction) pair (a point that stands for several).
  void add(std::int32_t truth, std::int32_t predicted, std::int64_t times) {
    if (times < 0) fail("ConfusionMatrix::add", "a negative number of points (" + std::to_string(times) + ")");
    if (truth == -1) return;
    add(truth, predicted);
    counts_[static_cast<std::size_t>(truth * num_classes_ + predicted)] += times - 1;
  }
  /// Adds every point of two equally long class vectors.
  void add(std::span<const std::int32_t> truth, std::span<const std::int32_t> predicted) {
    if (truth.size() != predicted.size())
      fail("ConfusionMatrix::add", std::to_string(truth.size()) + " true classes but " +
                                       std::to_string(predicted.size()) + " predictions");
    for (std::size_t i = 0; i < truth.size(); ++i) add(truth[i], predicted[i]);
  }
  /// Adds another matrix of the same size (e.g. one per file or per rank).
  void merge(const ConfusionMatrix& other) {
    if (other.num_classes_ != num_classes_) fail("ConfusionMatrix::merge", "class counts differ");
    for (std::size_t i = 0; i < counts_.size(); ++i) counts_[i] += other.counts_[i];
  }

  /// Points of true class t predicted as p.
  std::int64_t count(index_t t, index_t p) const { return counts_[static_cast<std::size_t>(t * num_classes_ + p)]; }
  std::int64_t total() const {
    std::int64_t s = 0;
    for (const auto v : counts_) s += v;
    return s;
  }
  std::int64_t true_positives(index_t c) const { return count(c, c); }
  /// Points whose truth is c.
  std::int64_t support(index_t c) const {
    std::int64_t s = 0;
    for (index_t p = 0; p < num_classes_; ++p) s += count(c, p);
    return s;
  }
  /// Points predicted as c.
  std::int64_t predicted(index_t c) const {
    std::int64_t s = 0;
    for (index_t t = 0; t < num_classes_; ++t) s += count(t, c);
    return s;
  }
  bool present(index_t c) const { return support(c) > 0 || predicted(c) > 0; }

  /// tp / predicted
  double precision(index_t c) const { return ratio(c, true_positives(c), predicted(c)); }
  /// tp / support
  double recall(index_t c) const { return ratio(c, true_positives(c), support(c)); }
  /// 2 tp / (support + predicted)
  double f1(index_t c) const { return ratio(c, 2 * true_positives(c), support(c) + predicted(c)); }
  /// tp / (support + predicted - tp)
  double iou(index_t c) const { return ratio(c, true_positives(c), support(c) + predicted(c) - true_positives(c)); }
  /// Correct points over all counted points (NaN when none was counted).
  double overall_accuracy() const {
    std::int64_t correct = 0;
    for (index_t c = 0; c < num_classes_; ++c) correct += true_positives(c);
    const std::int64_t n = total();
    return n > 0 ? static_cast<double>(correct) / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN();
  }
  /// Mean over present classes (NaN when none is present).
  double mean_iou() const { return mean([this](index_t c) { return iou(c); }); }
  double mean_f1() const { return mean([this](index_t c) { return f1(c); }); }
  /// Number of present classes (those the means average over).
  index_t num_present() const {
    index_t n = 0;
    for (index_t c = 0; c < num_classes_; ++c) n += present(c) ? 1 : 0;
    return n;
  }

  /// Per-class metrics as an aligned text table followed by OA, mIoU and mean F1.
  /// `names` may be empty (classes are then numbered).
  std::string table(const std::vector<std::string>& names = {}) const;

  /// CSV: one row per class `class,name,support,predicted,precision,recall,f1,iou` (metrics empty
  /// for absent classes), then rows `overall_accuracy`, `mean_iou`, `mean_f1` in the name column.
  std::string to_csv(const std::vector<std::string>& names = {}) const;

  /// JSON: {"num_classes", "total", "overall_accuracy", "mean_iou", "mean_f1", "classes": [{"index",
  /// "name", "present", "support", "predicted", "precision", "recall", "f1", "iou"}], "matrix": rows
  /// of true classes}. Absent classes have null metrics.
  nlohmann::json to_json(const std::vector<std::string>& names = {}) const;

  void write_csv(const std::string& path, const std::vector<std::string>& names = {}) const;
  void write_json(const std::string& path, const std::vector<std::string>& names = {}) const;

 private:
  double ratio(index_t c, std::int64_t num, std::int64_t den) const {
    if (!present(c)) return std::numeric_limits<double>::quiet_NaN();
    return den > 0 ? static_cast<double>(num) / static_cast<double>(den) : 0.0;
  }
  template <class Metric>
  double mean(Metric&& metric) const {
    double sum = 0.0;
    index_t n = 0;
    for (index_t c = 0; c < num_classes_; ++c)
      if (present(c)) sum += metric(c), ++n;
    return n > 0 ? sum / static_cast<double>(n) : std::numeric_limits<double>::quiet_NaN();
  }
  std::string class_name(const std::vector<std::string>& names, index_t c) const {
    return static_cast<index_t>(names.size()) > c ? names[static_cast<std::size_t>(c)] : std::to_string(c);
  }
  static void write_text(const std::string& path, const std::string& text, const char* where);

  index_t num_classes_;
  std::vector<std::int64_t> counts_;
};

#if DVS_BODIES
DVS_INLINE std::string ConfusionMatrix::table(const std::vector<std::string>& names) const {
  std::size_t width = 5;
  for (index_t c = 0; c < num_classes_; ++c) width = std::max(width, class_name(names, c).size());
  std::string out;
  char buf[256];
  std::snprintf(buf, sizeof buf, "%-*s %12s %12s %9s %9s %9s %9s\n", static_cast<int>(width), "class", "support",
                "predicted", "precision", "recall", "F1", "IoU");
  out += buf;
  for (index_t c = 0; c < num_classes_; ++c) {
    const std::string name = class_name(names, c);
    if (!present(c)) {
      std::snprintf(buf, sizeof buf, "%-*s %12d %12d %9s %9s %9s %9s\n", static_cast<int>(width), name.c_str(), 0, 0,
                    "-", "-", "-", "-");
    } else {
      std::snprintf(buf, sizeof buf, "%-*s %12lld %12lld %9.4f %9.4f %9.4f %9.4f\n", static_cast<int>(width),
                    name.c_str(), static_cast<long long>(support(c)), static_cast<long long>(predicted(c)),
                    precision(c), recall(c), f1(c), iou(c));
    }
    out += buf;
  }
  std::snprintf(buf, sizeof buf, "points %lld, classes present %td of %td: OA %.4f  mIoU %.4f  mean F1 %.4f\n",
                static_cast<long long>(total()), num_present(), num_classes_, overall_accuracy(), mean_iou(),
                mean_f1());
  out += buf;
  return out;
}

DVS_INLINE std::string ConfusionMatrix::to_csv(const std::vector<std::string>& names) const {
  std::string out = "class,name,support,predicted,precision,recall,f1,iou\n";
  const auto num = [](double v) {
    if (std::isnan(v)) return std::string();
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6f", v);
    return std::string(buf);
  };
  for (index_t c = 0; c < num_classes_; ++c)
    out += std::to_string(c) + "," + class_name(names, c) + "," + std::to_string(support(c)) + "," +
           std::to_string(predicted(c)) + "," + num(precision(c)) + "," + num(recall(c)) + "," + num(f1(c)) + "," +
           num(iou(c)) + "\n";
  out += ",overall_accuracy,,,," + num(overall_accuracy()) + ",,\n";
  out += ",mean_iou,,,,,," + num(mean_iou()) + "\n";
  out += ",mean_f1,,,,,," + num(mean_f1()) + "\n";
  return out;
}

DVS_INLINE nlohmann::json ConfusionMatrix::to_json(const std::vector<std::string>& names) const {
  const auto num = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
  nlohmann::json j;
  j["num_classes"] = num_classes_;
  j["total"] = total();
  j["overall_accuracy"] = num(overall_accuracy());
  j["mean_iou"] = num(mean_iou());
  j["mean_f1"] = num(mean_f1());
  j["classes"] = nlohmann::json::array();
  for (index_t c = 0; c < num_classes_; ++c)
    j["classes"].push_back({{"index", c},
                            {"name", class_name(names, c)},
                            {"present", present(c)},
                            {"support", support(c)},
                            {"predicted", predicted(c)},
                            {"precision", num(precision(c))},
                            {"recall", num(recall(c))},
                            {"f1", num(f1(c))},
                            {"iou", num(iou(c))}});
  j["matrix"] = nlohmann::json::array();
  for (index_t t = 0; t < num_classes_; ++t) {
    auto row = nlohmann::json::array();
    for (index_t p = 0; p < num_classes_; ++p) row.push_back(count(t, p));
    j["matrix"].push_back(row);
  }
  return j;
}

DVS_INLINE void ConfusionMatrix::write_csv(const std::string& path, const std::vector<std::string>& names) const {
  write_text(path, to_csv(names), "ConfusionMatrix::write_csv");
}

DVS_INLINE void ConfusionMatrix::write_json(const std::string& path, const std::vector<std::string>& names) const {
  write_text(path, to_json(names).dump(2) + "\n", "ConfusionMatrix::write_json");
}

DVS_INLINE void ConfusionMatrix::write_text(const std::string& path, const std::string& text, const char* where) {
  std::ofstream out(path, std::ios::binary);
  if (!out) fail(where, "cannot write '" + path + "'");
  out << text;
  if (!out) fail(where, "writing '" + path + "' failed");
}
#endif  // DVS_BODIES

}  // namespace dvs
