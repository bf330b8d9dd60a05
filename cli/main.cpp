// dvs: train, classify, evaluate and inspect from the command line (see docs/cli.md).
// A thin shell over the library: every step is a dvs:: function; this file parses arguments,
// prints, and turns errors into one line on stderr with exit status 1.
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "class_colours.hpp"
#include "commands.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/data/label_smoothing.hpp"
#include "dvs/data/prior_adaptation.hpp"
#include "dvs/data/prior_correction.hpp"
#include "dvs/data/probability_average.hpp"
#include "dvs/eval/confusion_matrix.hpp"
#include "dvs/eval/prior_shift.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/safetensors.hpp"
#include "dvs/io/write_cloud.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/pipeline/cloud_summary.hpp"
#include "dvs/pipeline/raster_image.hpp"
#include "dvs/synth/synthesize_street.hpp"
#include "png_file.hpp"
#include "ranks.hpp"

namespace dvs_cli {
namespace {

bool ends_with(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

/// A line for the user beside the results (a label report): stderr, so stdout stays the results.
void print_note(const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); }

void write_text(const std::string& path, const std::string& text) {
  dvs::AtomicFile f(path);
  f.write(text);
  f.commit();
}

struct EvalCommand {
  std::vector<std::string> preds, truths;  ///< paired in order
  std::string class_map, csv, json, png;
  std::string pred_field = "class";
  dvs::ReadOptions truth_read;
};

/// One (prediction, truth) pair as classes, checked.
struct EvalPair {
  std::string pred_path, truth_path;
  std::vector<std::int32_t> truth, pred;
};

EvalPair read_eval_pair(const EvalCommand& c, const std::string& pred_path, const std::string& truth_path,
                        const dvs::ClassMap* map) {
  dvs::ReadOptions pred_read;
  pred_read.label_field = c.pred_field;
  dvs::PointCloud pred = dvs::read_cloud(pred_path, pred_read);
  dvs::PointCloud truth = dvs::read_cloud(truth_path, c.truth_read);
  if (!pred.has_labels()) dvs::fail(pred_path, "has no '" + c.pred_field + "' field with predicted classes");
  if (!truth.has_labels()) dvs::fail(truth_path, "has no labels");
  if (pred.size() != truth.size())
    dvs::fail(pred_path, "has " + std::to_string(pred.size()) + " points, " + truth_path + " " + std::to_string(truth.size()));
  EvalPair pair{pred_path, truth_path,
                map != nullptr ? dvs::map_labels_reporting(*map, truth.labels, truth_path, print_note) : std::move(truth.labels),
                std::move(pred.labels)};
  for (auto v : pair.pred) {
    if (map != nullptr && (v < 0 || v >= map->num_classes()))
      dvs::fail(pred_path, "predicted class " + std::to_string(v) + " outside 0.." + std::to_string(map->num_classes() - 1));
    if (v < 0) dvs::fail(pred_path, "predicted class " + std::to_string(v) + " is negative");
  }
  for (auto v : pair.truth)
    if (v < -1) dvs::fail(truth_path, "negative label " + std::to_string(v) + " (give --class-map to map raw ids)");
  return pair;
}

int run_eval(const EvalCommand& c) {
  if (c.preds.size() != c.truths.size())
    dvs::fail("--truth", "names " + std::to_string(c.truths.size()) + " file(s) but --pred " +
                             std::to_string(c.preds.size()) + "; they are paired in order");
  std::unique_ptr<dvs::ClassMap> map;
  std::vector<std::string> names;
  if (!c.class_map.empty()) {
    map = std::make_unique<dvs::ClassMap>(dvs::resolve_class_map(c.class_map));
    names = map->names();
  }
  // All pairs first: without a map the class count is the largest index of any file, and every
  // file's matrix must have that size to be summed.
  std::vector<EvalPair> pairs;
  dvs::index_t classes = map != nullptr ? map->num_classes() : 0;
  for (std::size_t k = 0; k < c.preds.size(); ++k) {
    pairs.push_back(read_eval_pair(c, c.preds[k], c.truths[k], map.get()));
    if (map == nullptr)
      for (const auto* v : {&pairs.back().truth, &pairs.back().pred})
        for (const auto x : *v) classes = std::max<dvs::index_t>(classes, x + 1);
  }
  dvs::ConfusionMatrix cm(std::max<dvs::index_t>(classes, 1));
  nlohmann::json files = nlohmann::json::array();
  for (const EvalPair& pair : pairs) {
    dvs::ConfusionMatrix one(cm.num_classes());
    one.add(pair.truth, pair.pred);
    cm.merge(one);
    if (pairs.size() == 1) break;  // one pair: the table alone, as it always was
    std::printf("%s vs %s: %zu points, %lld scored, OA %.4f  mIoU %.4f\n", pair.pred_path.c_str(),
                pair.truth_path.c_str(), pair.truth.size(), static_cast<long long>(one.total()),
                one.overall_accuracy(), one.mean_iou());
    const auto num = [](double v) { return std::isnan(v) ? nlohmann::json(nullptr) : nlohmann::json(v); };
    files.push_back({{"pred", pair.pred_path},
                     {"truth", pair.truth_path},
                     {"points", pair.truth.size()},
                     {"total", one.total()},
                     {"overall_accuracy", num(one.overall_accuracy())},
                     {"mean_iou", num(one.mean_iou())}});
  }
  if (pairs.size() > 1) std::printf("all %zu files:\n", pairs.size());
  std::printf("%s", cm.table(names).c_str());
  if (!c.csv.empty()) write_text(c.csv, cm.to_csv(names));
  if (!c.json.empty()) {
    nlohmann::json j = cm.to_json(names);
    if (pairs.size() > 1) j["files"] = files;
    write_text(c.json, j.dump(2) + "\n");
  }
  if (!c.png.empty()) write_png(c.png, dvs::render_confusion(cm, class_colours(names, cm.num_classes(), c.class_map), 40, names));
  return 0;
}

struct SmoothCommand {
  std::string input, output;
  std::string pred_field = "class";
  dvs::SmoothingOptions options;
};

int run_smooth(const SmoothCommand& c) {
  if (c.options.k < 1) dvs::fail("--k", "must be at least 1, got " + std::to_string(c.options.k));
  if (!(c.options.radius >= 0.0f)) dvs::fail("--radius", "must be positive (or 0: no limit)");
  dvs::ReadOptions read;
  read.label_field = c.pred_field;
  dvs::PointCloud cloud = dvs::read_cloud(c.input, read);
  if (!cloud.has_labels()) dvs::fail(c.input, "has no '" + c.pred_field + "' field with predicted classes");
  cloud.choose_offset();
  const dvs::SmoothedLabels smoothed = dvs::smooth_labels(dvs::SpatialIndex(cloud.local_positions()), cloud.labels, c.options);
  // A relabelled point takes the fields that describe its class (as dvs classify writes them)
  // from its nearest neighbour of the new class; every other field stays as it was.
  for (const char* field : {"confidence", "red", "green", "blue"})
    if (dvs::Attribute* a = cloud.find_attribute(field)) {
      const std::vector<float> before = a->values;
      for (std::size_t i = 0; i < before.size(); ++i) a->values[i] = before[static_cast<std::size_t>(smoothed.source[i])];
    }
  cloud.labels = smoothed.classes;
  dvs::WriteOptions write;
  write.label_field = c.pred_field;
  dvs::write_cloud(c.output, cloud, write);
  std::printf("wrote %s: %lld of %lld points changed class (k %lld", c.output.c_str(),
              static_cast<long long>(smoothed.changed), static_cast<long long>(cloud.size()),
              static_cast<long long>(c.options.k));
  if (c.options.radius > 0.0f) std::printf(", radius %g m", static_cast<double>(c.options.radius));
  std::printf(")\n");
  return 0;
}

struct ReweightCommand {
  std::string input, output, class_map;
  std::vector<double> weights;            ///< given directly, or
  double exponent = -1.0;                 ///< with priors_from: w_c = f_c^exponent
  std::vector<std::string> priors_from;   ///< labelled files giving the class frequencies f_c
  dvs::ReadOptions priors_read;
  bool adapt = false;                     ///< f_c: the input's own priors, by EM on its probabilities
};

std::string format_weights(const std::vector<double>& w) {
  std::string out;
  char buf[32];
  for (const double v : w) {
    std::snprintf(buf, sizeof buf, "%s%.6g", out.empty() ? "" : " ", v);
    out += buf;
  }
  return out;
}

/// Class weights f^exponent from the class frequencies f of labelled files (mapped by `map`);
/// prints the frequencies.
/// A --prior-exponent value: a finite number >= 0 (the whole text).
double parse_exponent(const std::string& option, const std::string& text) {
  std::size_t used = 0;
  double a = -1.0;
  try {
    a = std::stod(text, &used);
  } catch (const std::exception&) {
    used = 0;
  }
  if (used != text.size() || !(a >= 0.0) || !std::isfinite(a))
    dvs::fail(option, "expected tune or a number >= 0, got '" + text + "'");
  return a;
}

std::vector<double> frequencies_from_files(const std::vector<std::string>& files, const dvs::ReadOptions& read,
                                           const dvs::ClassMap& map) {
  std::vector<std::int32_t> all;
  for (const auto& path : files) {
    const dvs::PointCloud cloud = dvs::read_cloud(path, read);
    if (!cloud.has_labels()) dvs::fail(path, "has no labels to count class frequencies from");
    const std::vector<std::int32_t> mapped = dvs::map_labels_reporting(map, cloud.labels, path, print_note);
    all.insert(all.end(), mapped.begin(), mapped.end());
  }
  const std::vector<double> f = dvs::class_frequencies(all, map.num_classes());
  std::printf("class frequencies of %zu file(s): %s\n", files.size(), format_weights(f).c_str());
  return f;
}

std::vector<double> weights_from_priors(const std::vector<std::string>& files, const dvs::ReadOptions& read,
                                        const dvs::ClassMap& map, double exponent) {
  return dvs::prior_weights(frequencies_from_files(files, read, map), exponent);
}

/// The prob_<class> fields of a file classified with --probabilities, as rows of one per class.
std::vector<float> probability_rows(const dvs::PointCloud& cloud, const dvs::ClassMap& map, const std::string& path,
                                    const std::string& map_name) {
  std::vector<const dvs::Attribute*> columns;
  for (const auto& name : map.names()) {
    const dvs::Attribute* a = cloud.find_attribute(probability_field(name));
    if (a == nullptr)
      dvs::fail(path, "has no field '" + probability_field(name) + "' (classify with --probabilities, same classes as " +
                          map_name + ")");
    columns.push_back(a);
  }
  const auto n = static_cast<std::size_t>(cloud.size());
  std::vector<float> rows(n * columns.size());
  for (std::size_t i = 0; i < n; ++i)
    for (std::size_t k = 0; k < columns.size(); ++k) rows[i * columns.size() + k] = columns[k]->values[i];
  return rows;
}

int run_reweight(const ReweightCommand& c) {
  const dvs::ClassMap map = dvs::resolve_class_map(c.class_map);
  const dvs::index_t classes = map.num_classes();
  const bool from_priors = !c.priors_from.empty();
  if (int(from_priors) + int(!c.weights.empty()) + int(c.adapt) != 1)
    dvs::fail("dvs reweight", "give one of --class-weights, --priors-from with --prior-exponent, or --adapt-priors");
  if (from_priors && c.exponent < 0.0) dvs::fail("--priors-from", "needs --prior-exponent (a number >= 0)");
  if (!from_priors && !c.adapt && c.exponent >= 0.0) dvs::fail("--prior-exponent", "needs --priors-from or --adapt-priors");

  dvs::ReadOptions read;
  read.label_field = "class";
  dvs::PointCloud cloud = dvs::read_cloud(c.input, read);
  const std::vector<float> rows = probability_rows(cloud, map, c.input, c.class_map);
  const std::size_t n = static_cast<std::size_t>(cloud.size());
  const auto width = static_cast<std::size_t>(classes);

  std::vector<double> weights = c.weights;
  if (from_priors) weights = weights_from_priors(c.priors_from, c.priors_read, map, c.exponent);
  if (c.adapt) {
    const dvs::PriorAdaptation adapted = dvs::adapt_priors(rows, classes);
    std::printf("class priors of %s (EM on its probabilities, %d iteration(s)%s): %s\n", c.input.c_str(),
                adapted.iterations, adapted.converged ? "" : ", not converged", format_weights(adapted.priors).c_str());
    weights = dvs::prior_weights(adapted.priors, c.exponent >= 0.0 ? c.exponent : 1.0);
  }
  dvs::check_class_weights(weights, classes);
  std::printf("class weights (for dvs classify --class-weights): %s\n", format_weights(weights).c_str());
  std::vector<std::int32_t> labels(n);
  std::vector<float> confidence(n);
  long long changed = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const dvs::WeightedChoice choice = dvs::apply_class_weights(rows.data() + i * width, weights);
    labels[i] = choice.best;
    confidence[i] = choice.confidence;
    if (cloud.has_labels() && cloud.labels[i] != choice.best) ++changed;
  }
  cloud.labels = std::move(labels);
  cloud.set_attribute("confidence", std::move(confidence));
  if (cloud.find_attribute("red") != nullptr) set_class_colours(cloud, class_colours(map.names(), classes, c.class_map));
  dvs::WriteOptions write;
  write.label_field = "class";
  dvs::write_cloud(c.output, cloud, write);
  std::printf("wrote %s: %lld of %zu points changed class\n", c.output.c_str(), changed, n);
  return 0;
}

struct AverageCommand {
  std::vector<std::string> inputs;  ///< classifications of one cloud, the same points in the same order
  std::string output, class_map;
};

/// Fails, naming both files and the first point that differs, unless `cloud` holds `first`'s points
/// in its order: averaging the classes of different points would be meaningless.
void check_same_points(const dvs::PointCloud& first, const std::string& first_path, const dvs::PointCloud& cloud,
                       const std::string& path) {
  if (cloud.size() != first.size())
    dvs::fail(path, "has " + std::to_string(cloud.size()) + " points where " + first_path + " has " +
                        std::to_string(first.size()) + " (give classifications of one cloud)");
  for (std::size_t i = 0; i < first.x.size(); ++i)
    if (cloud.x[i] != first.x[i] || cloud.y[i] != first.y[i] || cloud.z[i] != first.z[i]) {
      char where[160];
      std::snprintf(where, sizeof where, "point %zu is at (%.3f, %.3f, %.3f) where %s has (%.3f, %.3f, %.3f)", i, cloud.x[i],
                    cloud.y[i], cloud.z[i], first_path.c_str(), first.x[i], first.y[i], first.z[i]);
      dvs::fail(path, std::string(where) + " (give classifications of one cloud, in the same point order)");
    }
}

int run_average(const AverageCommand& c) {
  if (c.inputs.size() < 2) dvs::fail("dvs average", "give at least two classified files to average");
  const dvs::ClassMap map = dvs::resolve_class_map(c.class_map);
  const dvs::index_t classes = map.num_classes();
  dvs::ReadOptions read;
  read.label_field = "class";
  dvs::PointCloud out = dvs::read_cloud(c.inputs.front(), read);
  std::vector<std::vector<float>> members;
  std::vector<std::vector<std::int32_t>> member_labels;
  members.push_back(probability_rows(out, map, c.inputs.front(), c.class_map));
  member_labels.push_back(out.labels);
  for (std::size_t m = 1; m < c.inputs.size(); ++m) {
    const dvs::PointCloud cloud = dvs::read_cloud(c.inputs[m], read);
    check_same_points(out, c.inputs.front(), cloud, c.inputs[m]);
    members.push_back(probability_rows(cloud, map, c.inputs[m], c.class_map));
    member_labels.push_back(cloud.labels);
  }
  const std::vector<float> mean = dvs::average_probability_rows(members, classes);
  members.clear();
  const auto n = static_cast<std::size_t>(out.size());
  const auto width = static_cast<std::size_t>(classes);
  // The network's own argmax of the mean: a prior correction is dvs reweight's, applied after.
  const std::vector<double> unweighted(width, 1.0);
  std::vector<std::int32_t> labels(n);
  std::vector<float> confidence(n);
  for (std::size_t i = 0; i < n; ++i) {
    const dvs::WeightedChoice choice = dvs::apply_class_weights(mean.data() + i * width, unweighted);
    labels[i] = choice.best;
    confidence[i] = choice.confidence;
  }
  const auto names = map.names();
  for (std::size_t k = 0; k < width; ++k) {
    std::vector<float> column(n);
    for (std::size_t i = 0; i < n; ++i) column[i] = mean[i * width + k];
    out.set_attribute(probability_field(names[k]), std::move(column));
  }
  std::string changed;
  for (std::size_t m = 0; m < c.inputs.size(); ++m) {
    changed += m == 0 ? "" : ", ";
    if (member_labels[m].size() != n) {
      changed += c.inputs[m] + " has no class field";
      continue;
    }
    long long differ = 0;
    for (std::size_t i = 0; i < n; ++i) differ += member_labels[m][i] != labels[i] ? 1 : 0;
    changed += std::to_string(differ) + " from " + c.inputs[m] + "'s";
  }
  out.labels = std::move(labels);
  out.set_attribute("confidence", std::move(confidence));
  if (out.find_attribute("red") != nullptr) set_class_colours(out, class_colours(names, classes, c.class_map));
  dvs::WriteOptions write;
  write.label_field = "class";
  dvs::write_cloud(c.output, out, write);
  std::printf("wrote %s: the mean probabilities of %zu classifications of %zu points, each point the class of the "
              "highest mean, without prior correction (dvs reweight applies one); classes differing %s\n",
              c.output.c_str(), c.inputs.size(), n, changed.c_str());
  return 0;
}

struct PriorShiftCommand {
  std::string input, truth, class_map, csv;
  std::vector<std::string> priors_from;  ///< labelled files (the training files) giving f
  std::vector<double> exponents{0.0, 0.25, 0.5, 0.75, 1.0};  ///< with priors_from: weights f^A
  std::vector<double> adapt_exponents{0.5, 1.0};  ///< weights pi^A from each scene's own priors
  std::vector<double> factors{8.0};               ///< each class's odds times F and 1/F
  dvs::ReadOptions truth_read, priors_read;
};

int run_prior_shift(const PriorShiftCommand& c) {
  const dvs::ClassMap map = dvs::resolve_class_map(c.class_map);
  const dvs::index_t classes = map.num_classes();
  if (!c.priors_from.empty() && c.exponents.empty()) dvs::fail("--priors-from", "needs at least one --exponents value");
  for (const double a : c.exponents)
    if (!(a >= 0.0) || !std::isfinite(a)) dvs::fail("--exponents", "expected numbers >= 0, got " + format_weights({a}));
  for (const double a : c.adapt_exponents)
    if (!(a >= 0.0) || !std::isfinite(a)) dvs::fail("--adapt-exponents", "expected numbers >= 0, got " + format_weights({a}));
  const dvs::PointCloud cloud = dvs::read_cloud(c.input, dvs::ReadOptions{});
  const std::vector<float> rows = probability_rows(cloud, map, c.input, c.class_map);
  const dvs::PointCloud truth_cloud = dvs::read_cloud(c.truth, c.truth_read);
  if (!truth_cloud.has_labels()) dvs::fail(c.truth, "has no labels");
  if (truth_cloud.size() != cloud.size())
    dvs::fail(c.input, "has " + std::to_string(cloud.size()) + " points, " + c.truth + " " + std::to_string(truth_cloud.size()));
  const std::vector<std::int32_t> truth = dvs::map_labels_reporting(map, truth_cloud.labels, c.truth, print_note);

  std::vector<dvs::PriorCorrection> corrections;
  if (!c.priors_from.empty()) {
    const std::vector<double> f = frequencies_from_files(c.priors_from, c.priors_read, map);
    for (const double a : c.exponents) corrections.push_back({"training-file frequencies ^ " + format_weights({a}), dvs::prior_weights(f, a), false, a});
  }
  for (const double a : c.adapt_exponents) corrections.push_back({"adapted priors ^ " + format_weights({a}), {}, true, a});
  if (corrections.empty()) dvs::fail("dvs prior-shift", "no correction to compare: give --priors-from or --adapt-exponents");

  const std::vector<double> own = dvs::class_frequencies(truth, classes);
  const std::vector<dvs::ClassMixScene> scenes = dvs::class_mix_scenes(own, map.names(), c.factors);
  const dvs::PriorShiftComparison result = dvs::compare_prior_corrections(truth, rows, classes, scenes, corrections);

  std::printf("%s: %zu labelled points; scenes: its own class mix (%s), then each class's odds times and divided by",
              c.truth.c_str(), truth.size() - static_cast<std::size_t>(std::count(truth.begin(), truth.end(), -1)),
              format_weights(own).c_str());
  for (const double f : c.factors) std::printf(" %s", format_weights({f}).c_str());
  std::printf("\nmIoU of each correction (rows) in each scene (columns):\n%-34s", "correction");
  for (const auto& scene : scenes) std::printf(" %13s", scene.name.c_str());
  std::printf(" %8s %8s %8s\n", "worst", "mean", "regret");
  std::string csv = "correction,kind,exponent";
  for (const auto& scene : scenes) csv += "," + scene.name;
  csv += ",worst,mean,regret,chosen\n";
  char cell[64];
  for (std::size_t k = 0; k < corrections.size(); ++k) {
    std::printf("%-34s", corrections[k].name.c_str());
    csv += corrections[k].name + "," + (corrections[k].adapt ? "adapted" : "training") + "," + format_weights({corrections[k].exponent});
    for (const double v : result.mean_iou[k]) {
      std::printf(" %13.4f", v);
      std::snprintf(cell, sizeof cell, ",%.6f", v);
      csv += cell;
    }
    std::printf(" %8.4f %8.4f %8.4f%s\n", result.worst[k], result.mean[k], result.regret[k], k == result.chosen ? "  <- chosen" : "");
    std::snprintf(cell, sizeof cell, ",%.6f,%.6f,%.6f,%d\n", result.worst[k], result.mean[k], result.regret[k],
                  k == result.chosen ? 1 : 0);
    csv += cell;
  }
  std::printf("regret: the most a correction falls short of the best one of any scene\n"
              "chosen (least regret, then best mean): %s (regret %.4f, worst %.4f, mean %.4f, own mix %.4f)\n",
              corrections[result.chosen].name.c_str(), result.regret[result.chosen], result.worst[result.chosen],
              result.mean[result.chosen], result.mean_iou[result.chosen].front());
  if (!c.csv.empty()) write_text(c.csv, csv);
  return 0;
}

int info_checkpoint(const std::string& path) {
  const dvs::SafetensorsFile file = dvs::SafetensorsFile::read(path);
  const dvs::ModelInfo info = dvs::read_model_info(file);
  long long parameters = 0, state = 0;
  for (const auto& [name, e] : file.entries()) {
    long long n = 1;
    for (auto d : e.shape) n *= d;
    const bool is_state = ends_with(name, "running_mean") || ends_with(name, "running_var") || ends_with(name, "num_batches_tracked");
    (is_state ? state : parameters) += n;
  }
  std::printf("file:        %s\n", path.c_str());
  std::printf("format:      dvs checkpoint (safetensors)\n");
  std::printf("model:       %s\n", info.model_type.c_str());
  std::printf("classes:     %lld\n", static_cast<long long>(dvs::read_num_classes(file)));
  for (std::size_t c = 0; c < info.class_names.size(); ++c) {
    std::printf("  %2zu %s", c, info.class_names[c].c_str());
    if (c < info.class_frequencies.size()) std::printf("  (%.4f%% of the training points)", 100.0 * info.class_frequencies[c]);
    std::printf("\n");
  }
  if (info.prior_adapt_exponent >= 0.0)
    std::printf("prior:       the cloud's own class priors (EM) ^ %g (dvs classify's default correction; the fixed one "
                "of least regret: class frequencies ^ %g)\n", info.prior_adapt_exponent, std::max(info.prior_exponent, 0.0));
  else if (info.prior_exponent >= 0.0)
    std::printf("prior:       class frequencies ^ %g (dvs classify's default correction)\n", info.prior_exponent);
  else
    std::printf("prior:       none recorded\n");
  std::printf("voxel sizes:");
  for (double d : info.voxel_sizes) std::printf(" %g", d);
  std::printf(" m\ngrid:        %lld^3, %lld input channel(s)\n", static_cast<long long>(info.grid_size),
              static_cast<long long>(info.input_channels));
  std::printf("parameters:  %lld (+ %lld BatchNorm statistics)\n", parameters, state);
  std::printf("tensors:     %zu\n", file.entries().size());
  std::printf("dvs version: %s\n", file.meta("dvs_version", "unknown").c_str());
  return 0;
}

int run_info(const std::string& path, const dvs::ReadOptions& read) {
  if (ends_with(path, ".safetensors")) return info_checkpoint(path);
  std::printf("%s", dvs::describe_cloud_file(path, read).c_str());
  return 0;
}

int run_synth(std::uint64_t seed, bool small, double length, const std::string& out) {
  dvs::StreetConfig config = small ? dvs::StreetConfig::small() : dvs::StreetConfig{};
  config.seed = seed;
  if (length > 0.0) config.length = length;
  const dvs::PointCloud cloud = dvs::synthesize_street(config);
  dvs::write_cloud(out, cloud);
  std::printf("wrote %s: %lld points, street of %g m, seed %llu\n", out.c_str(), static_cast<long long>(cloud.size()),
              config.length, static_cast<unsigned long long>(seed));
  return 0;
}

/// One metrics.csv column per epoch (NaN where a row has no value); fails naming the file and line.
std::vector<double> read_metrics_column(const std::string& csv_path, const std::string& column) {
  std::ifstream in(csv_path);
  if (!in) dvs::fail(csv_path, "cannot open");
  std::string line;
  if (!std::getline(in, line)) dvs::fail(csv_path, "is empty");
  std::vector<std::string> header;
  std::stringstream hs(line);
  for (std::string cell; std::getline(hs, cell, ',');) header.push_back(cell);
  std::size_t col = header.size();
  for (std::size_t k = 0; k < header.size(); ++k)
    if (header[k] == column) col = k;
  if (col == header.size()) dvs::fail(csv_path, "has no column '" + column + "'");
  std::vector<double> values;
  for (long long number = 2; std::getline(in, line); ++number) {
    std::vector<std::string> cells;
    std::stringstream ls(line);
    for (std::string cell; std::getline(ls, cell, ',');) cells.push_back(cell);
    if (col < cells.size() && !cells[col].empty()) {
      char* end = nullptr;
      const double v = std::strtod(cells[col].c_str(), &end);
      if (end == cells[col].c_str()) dvs::fail_at_line(csv_path, number, "'" + cells[col] + "' is not a number");
      values.push_back(v);
    } else {
      values.push_back(std::nan(""));
    }
  }
  if (values.empty()) dvs::fail(csv_path, "has no epoch rows");
  return values;
}

/// `dvs plot RUN...`: each argument a run folder (its metrics.csv) or a metrics file; one curve
/// per run, named by its folder in a legend when there are several.
int run_plot(const std::vector<std::string>& runs, const std::string& column, const std::string& out) {
  namespace fs = std::filesystem;
  std::vector<dvs::Curve> curves;
  for (const auto& run : runs) {
    if (!fs::exists(run)) dvs::fail(run, "no such run folder or metrics file");
    const fs::path path = fs::is_directory(run) ? fs::path(run) / "metrics.csv" : fs::path(run);
    const fs::path folder = fs::is_directory(run) ? fs::path(run) : path.parent_path();
    std::string name = fs::weakly_canonical(folder.empty() ? fs::path(".") : folder).filename().string();
    for (const auto& c : curves)
      if (c.name == name) name = run;  // two runs of one name: the argument as given
    curves.push_back({runs.size() > 1 ? name : std::string(), read_metrics_column(path.string(), column)});
  }
  write_png(out, dvs::render_curves(curves, 640, 400, column));
  std::printf("wrote %s (%zu run(s) of %s)\n", out.c_str(), curves.size(), column.c_str());
  return 0;
}

/// The one-line message of an error, with newlines folded (a message is always one line).
std::string one_line(std::string s) {
  for (auto& ch : s)
    if (ch == '\n' || ch == '\r') ch = ' ';
  return s;
}

}  // namespace
}  // namespace dvs_cli

int main(int argc, char** argv) {
  using namespace dvs_cli;
  try {
    Ranks::get().start(argc, argv);
  } catch (const std::exception& ex) {
    std::fprintf(stderr, "%s\n", one_line(ex.what()).c_str());
    return 1;
  }
  CLI::App app{"dvs: point-cloud semantic segmentation with the multi-scale voxel CNN MS3_DeepVoxScene"};
  app.require_subcommand(1);
  app.set_version_flag("--version", std::string("dvs ") + dvs::version_string);

  // train
  TrainCommand train;
  dvs::TrainConfig& tc = train.config;
  std::string train_model = "ms3", config_file;
  std::vector<double> voxel_sizes;
  bool no_augment = false;
  auto* t = app.add_subcommand("train", "train a model; writes a run folder (config, checkpoints, metrics.csv)");
  auto* o_model = t->add_option("--model", train_model, "ms3, ms1 or voxnet (default ms3)");
  auto* o_map = t->add_option("--class-map", tc.class_map, "built-in class map name or CSV file (default synthetic_street)");
  auto* o_train = t->add_option("--train", tc.train_files, "labelled training files");
  auto* o_val = t->add_option("--val", tc.val_files, "labelled validation files (classified after every epoch)");
  auto* o_out = t->add_option("--out", train.out_dir, "run folder to create");
  t->add_option("--resume", train.resume_dir, "continue the run in this folder (its config.json is used)");
  auto* o_config = t->add_option("--config", config_file, "JSON file of settings (keys as in RUN/config.json); flags override it");
  auto* o_epochs = t->add_option("--epochs", tc.epochs, "epochs (default 20; with --resume: new total)");
  auto* o_ppc = t->add_option("--points-per-class", tc.points_per_class, "training centres per class and epoch (default 1000)");
  auto* o_sexp = t->add_option("--sampling-exponent", tc.sampling_exponent,
                               "centres per class follow (class size)^B, same total (default 0: N per class; 1: natural frequencies)");
  auto* o_batch = t->add_option("--batch-size", tc.batch_size, "batch size (default 16)");
  auto* o_lr = t->add_option("--lr", tc.learning_rate, "Adam learning rate (default 1e-3)");
  auto* o_eps = t->add_option("--adam-eps", tc.adam_epsilon, "Adam epsilon (default 1e-8)");
  auto* o_decay = t->add_option("--lr-decay", tc.lr_decay, "learning rate factor per epoch (default 1: none; with --resume: from now on)");
  auto* o_noaug = t->add_flag("--no-augment", no_augment, "switch the six augmentations off");
  double sparsify_min_keep = 0.0;
  auto* o_sparsify = t->add_option("--sparsify", sparsify_min_keep,
                                   "a seventh augmentation, not the paper's: with probability 0.5 (config key "
                                   "augmentation.sparsify_probability) keep a share of each training neighbourhood's points "
                                   "drawn log-uniformly in [K, 1], as a farther scan sees the same surfaces (default: off)");
  double mix_probability = 0.0;
  auto* o_mix = t->add_option("--mix", mix_probability,
                              "an eighth augmentation, not the paper's: with probability P add to a training neighbourhood the "
                              "surroundings of another training point, turned at random, beyond 0.25 m of the centre (config key "
                              "augmentation.mix_clear_radius): context the training files never put beside a class (default: off)");
  bool keep_activations = false;
  auto* o_keep = t->add_flag("--keep-activations", keep_activations,
                             "keep every layer's output for the backward pass: 2-15 % faster MS3 training (measured), 3-4x the "
                             "memory (default: BatchNorm, PReLU and SE outputs recomputed, masked outputs kept compact; the "
                             "same weights either way)");
  auto* o_cell = t->add_option("--subsample", tc.subsample_cell, "training subsampling cell in metres (default 0.02)");
  auto* o_vs = t->add_option("--voxel-sizes", voxel_sizes, "voxel size per scale in metres (default: the model's)");
  auto* o_valcell = t->add_option("--val-cell", tc.val_cell, "validation: one classified point per cell of this size (default: finest voxel size)");
  bool no_val_refine = false;
  auto* o_noref = t->add_flag("--no-val-refine", no_val_refine,
                              "validation at --val-cell only (default: refined near class boundaries at 0.5 and 0.25 m where "
                              "finer than it, as dvs classify does)");
  std::string train_prior = "tune";
  auto* o_prior = t->add_option("--prior-exponent", train_prior,
                                "prior correction recorded for dvs classify: tune (default: chosen when training ends, "
                                "see --prior-rule) or a number >= 0, weights f^A of the training files' class frequencies f "
                                "(0: none)");
  auto* o_prule = t->add_option("--prior-rule", tc.prior_rule,
                                "with tune: regret (default: among f^0, f^0.25, ..., f^1 and the cloud's own priors by EM "
                                "^0.5 and ^1, the least regret over shifted class mixes of the validation files, else of the "
                                "training files; dvs prior-shift) or miou (f^0, f^0.1, ..., f^1.5 by the best mean IoU on "
                                "the training files, the rule of runs before it)")
                    ->check(CLI::IsMember({"regret", "miou"}));
  auto* o_pcell = t->add_option("--prior-cell", tc.prior_cell, "with tune: classify the files it chooses on at this cell (default 1 m; with regret refined at 0.5 and 0.25 m, as dvs classify is)");
  auto* o_seed = t->add_option("--seed", tc.seed, "random seed (default 1)");
  auto* o_threads = t->add_option("--threads", tc.threads, "voxelizer threads (default 0: DVS_THREADS, else all; under mpirun a share of the node's cores)");
  auto* o_field = t->add_option("--label-field", tc.label_field, "label field of the input files");
  auto* o_cols = t->add_option("--columns", tc.columns, "column spec of text input files, e.g. x,y,z,label");
  t->add_option("--stop-after", train.stop_after, "stop after this epoch, resumable later (default: never)");

  // classify
  ClassifyCommand classify;
  auto* c = app.add_subcommand("classify", "label every point of a cloud; writes it with `class` and `confidence`");
  c->add_option("--model", classify.checkpoint, "checkpoint (.safetensors, e.g. RUN/best.safetensors)")->required();
  c->add_option("input", classify.input, "point file to classify")->required();
  c->add_option("-o,--out", classify.output, "output point file (.ply .las .csv .txt .xyz .pts .bin)")->required();
  c->add_flag("--colour,--color", classify.colour, "add red/green/blue per class");
  c->add_option("--class-map", classify.class_map, "class map for the colours (default: from the checkpoint's classes)");
  c->add_option("--png", classify.png, "write a top view coloured by class");
  c->add_option("--profile", classify.profile,
                "write where the time went as JSON: seconds of reading, subsampling, gathering, voxelization, network, "
                "boundaries, transfer, writing; centres/s and points/s (a summary goes to stderr either way)");
  auto* cell_option = c->add_option("--cell", classify.config.cell,
                                    "one classified point per cell of this size, metres (default 1; 0: the finest voxel size)");
  c->add_option("--input-cell", classify.config.input_cell, "subsampling of the network's input, metres (default 0.02, as training)");
  c->add_option("--tile", classify.config.tile_size, "tile edge in metres; bounds memory (default 40; 0: one tile)");
  c->add_option("--batch-size", classify.config.batch_size, "centres per network call (default 16)");
  c->add_option("--threads", classify.config.threads, "voxelizer threads (default 0: DVS_THREADS, else all; under mpirun a share of the node's cores)");
  c->add_flag("--probabilities", classify.probabilities, "add the network's probability of every class (fields prob_<class>)");
  c->add_option("--class-weights", classify.config.class_weights,
                "one weight per class multiplying its probability before the argmax (see dvs reweight)");
  c->add_option("--views", classify.config.views,
                "test-time augmentation: mean probabilities over 1, 2, 4 or 8 views of each grid (quarter turns "
                "about z, then mirror images), at that many times the cost (default 1)");
  auto* refine_option =
      c->add_option("--refine", classify.config.refine_cells,
                    "finer cells, comma-separated, each finer than the one before (default 0.5,0.25; with --cell "
                    "alone, those finer than it): after the pass at --cell, points near a class boundary are "
                    "classified again from one centre per such cell")
          ->delimiter(',');
  bool no_refine = false;
  c->add_flag("--no-refine", no_refine, "classify at --cell only")->excludes(refine_option);
  std::vector<std::string> classify_priors_from;
  double classify_exponent = -1.0;
  c->add_option("--priors-from", classify_priors_from,
                "labelled files (e.g. the training files) whose class frequencies f give --class-weights f^A; "
                "needs --class-map and --prior-exponent; read as the input (see dvs reweight)");
  c->add_option("--prior-exponent", classify_exponent,
                "weights f^A of the class frequencies f (0: no correction, 1: full prior); f from --priors-from, "
                "else those the checkpoint recorded (default: the correction recorded when it was trained, which may "
                "adapt to the cloud's priors; dvs info shows it)");
  bool classify_adapt = false;
  c->add_flag("--adapt-priors", classify_adapt,
              "weights pi^A (A: --prior-exponent, default 1) from the cloud's own class priors pi, estimated after the "
              "coarse pass by EM on the network's probabilities (Saerens et al. 2002), instead of the training files' f");
  c->add_flag("--out-of-core", classify.out_of_core,
              "classify through tiles spilled to disk, memory bounded (default: when the in-memory path would exceed --memory-limit)");
  c->add_option("--memory-limit", classify.memory_limit,
                "bytes the in-memory path may take before out of core is chosen; also sizes the spill buffer (default: half the RAM)")
      ->transform(CLI::AsSizeValue(false));
  c->add_option("--work-dir", classify.work_dir, "out of core: the work folder (default OUTPUT.dvs-work; kept to resume a killed run)");
  c->add_option("--label-field", classify.read.label_field, "label field of the input");
  c->add_option("--columns", classify.read.columns, "column spec of a text input");

  // eval
  EvalCommand eval;
  auto* e = app.add_subcommand("eval", "compare predicted classes with ground truth: per-class IoU, OA, mIoU");
  e->add_option("--pred", eval.preds, "classified file(s) (from dvs classify)")->required();
  e->add_option("--truth", eval.truths, "labelled file(s) with the same points in the same order, paired with --pred in order; several pairs are scored together")->required();
  e->add_option("--class-map", eval.class_map, "maps the truth's raw labels to classes (default: truth holds class indices)");
  e->add_option("--pred-field", eval.pred_field, "field of the predicted classes (default class)");
  e->add_option("--truth-field", eval.truth_read.label_field, "label field of the truth");
  e->add_option("--columns", eval.truth_read.columns, "column spec of a text truth file");
  e->add_option("--csv", eval.csv, "write the metrics as CSV");
  e->add_option("--json", eval.json, "write the metrics and the confusion matrix as JSON");
  e->add_option("--png", eval.png, "write the row-normalised confusion matrix as a picture");

  // smooth
  SmoothCommand smooth;
  auto* sm = app.add_subcommand("smooth", "relabel every point with the majority class of its k nearest neighbours");
  sm->add_option("input", smooth.input, "classified point file (from dvs classify)")->required();
  sm->add_option("-o,--out", smooth.output, "output point file; every other field is kept")->required();
  sm->add_option("--k", smooth.options.k, "neighbours that vote, the point itself included (default 10)");
  sm->add_option("--radius", smooth.options.radius, "neighbours farther than this (metres) do not vote (default: no limit)");
  sm->add_option("--pred-field", smooth.pred_field, "field of the predicted classes (default class)");
  sm->add_option("--keep-classes", smooth.options.kept_classes,
                 "class indices whose points keep their class (they still vote): thin classes such as wire and pole");

  // reweight
  ReweightCommand reweight;
  auto* rw = app.add_subcommand("reweight", "relabel a classified file from its class probabilities times class weights (prior correction)");
  rw->add_option("input", reweight.input, "file classified with dvs classify --probabilities")->required();
  rw->add_option("-o,--out", reweight.output, "output point file; every other field is kept")->required();
  rw->add_option("--class-map", reweight.class_map, "the model's classes (names the prob_ fields; maps --priors-from labels)")->required();
  rw->add_option("--class-weights", reweight.weights, "one weight per class multiplying its probability");
  rw->add_option("--priors-from", reweight.priors_from, "labelled files (e.g. the training files) giving class frequencies f");
  rw->add_option("--prior-exponent", reweight.exponent, "with --priors-from: weights f^A (0: none, 1: full prior); with --adapt-priors: pi^A (default 1)");
  rw->add_flag("--adapt-priors", reweight.adapt,
               "weights from the input's own class priors pi, estimated by EM on its probabilities (Saerens et al. 2002; "
               "for a network trained on class-balanced samples)");
  rw->add_option("--label-field", reweight.priors_read.label_field, "label field of the --priors-from files");
  rw->add_option("--columns", reweight.priors_read.columns, "column spec of text --priors-from files");

  // average
  AverageCommand average;
  auto* av = app.add_subcommand("average", "average the class probabilities of several classifications of one cloud (an "
                                           "ensemble of networks or seeds); each point gets the class of the highest mean");
  av->add_option("inputs", average.inputs, "files classified with dvs classify --probabilities, the same points in the same order")
      ->required();
  av->add_option("-o,--out", average.output, "output point file: the first input's fields, with the mean prob_ fields, class "
                                             "and confidence")
      ->required();
  av->add_option("--class-map", average.class_map, "the models' classes (names the prob_ fields)")->required();

  // prior-shift
  PriorShiftCommand shift;
  auto* ps = app.add_subcommand("prior-shift",
                                "compare prior corrections on a labelled file under shifts of its class mix (each class's odds "
                                "times and divided by a factor); choose the one that falls least short of each scene's best");
  ps->add_option("input", shift.input, "file classified with dvs classify --probabilities")->required();
  ps->add_option("--truth", shift.truth, "labelled file with the same points in the same order")->required();
  ps->add_option("--class-map", shift.class_map, "the model's classes (names the prob_ fields; maps the labels)")->required();
  ps->add_option("--priors-from", shift.priors_from, "labelled files (the training files) whose class frequencies f give weights f^A");
  ps->add_option("--exponents", shift.exponents, "the exponents A of f^A compared (default 0,0.25,0.5,0.75,1)")->delimiter(',');
  ps->add_option("--adapt-exponents", shift.adapt_exponents,
                 "the exponents A of pi^A compared, pi each scene's own priors by EM (default 0.5,1)")
      ->delimiter(',');
  bool shift_no_adapt = false;
  ps->add_flag("--no-adapt", shift_no_adapt, "compare the training-file corrections alone");
  ps->add_option("--shift-factors", shift.factors, "factors F > 1: each class's odds times F and 1/F (default 8)")->delimiter(',');
  ps->add_option("--csv", shift.csv, "write the table as CSV (the chosen row marked 1)");
  ps->add_option("--truth-field", shift.truth_read.label_field, "label field of the truth");
  ps->add_option("--columns", shift.truth_read.columns, "column spec of a text truth file");
  ps->add_option("--label-field", shift.priors_read.label_field, "label field of the --priors-from files");

  // info
  std::string info_path;
  dvs::ReadOptions info_read;
  auto* i = app.add_subcommand("info", "describe a point file or a checkpoint");
  i->add_option("file", info_path, "point file or .safetensors checkpoint")->required();
  i->add_option("--label-field", info_read.label_field, "label field");
  i->add_option("--columns", info_read.columns, "column spec of a text file");

  // synth
  std::uint64_t synth_seed = 1;
  bool synth_small = false;
  double synth_length = 0.0;
  std::string synth_out;
  auto* s = app.add_subcommand("synth", "generate a labelled synthetic street (raw ids 1..9, map synthetic_street)");
  s->add_option("--seed", synth_seed, "scene seed (default 1)");
  s->add_flag("--small", synth_small, "60 m street, coarser scanner (~250k points) instead of 120 m (~3M)");
  s->add_option("--length", synth_length, "street length in metres (at least 10)");
  s->add_option("-o,--out", synth_out, "output point file")->required();

  // plot
  std::vector<std::string> plot_runs;
  std::string plot_out, plot_column = "val_miou";
  auto* p = app.add_subcommand("plot", "draw a metrics.csv column per epoch (default validation mIoU) as PNG, one curve per run");
  p->add_option("runs", plot_runs, "run folders (RUN or RUN/metrics.csv), one curve each")->required();
  p->add_option("-o,--out", plot_out, "output PNG")->required();
  p->add_option("--column", plot_column, "column to draw (default val_miou)");

  // forward
  ForwardCommand forward;
  auto* f = app.add_subcommand("forward", "run a checkpoint on NPY occupancy grids (N, K, n, n, n) and write its logits as NPY");
  f->add_option("--model", forward.checkpoint, "checkpoint (.safetensors)")->required();
  f->add_option("--grids", forward.grids, "grids, NPY (N, K, n, n, n) or (N, n, n, n), uint8 or float32")->required();
  f->add_option("--out", forward.output, "logits, NPY (N, classes) float32")->required();
  f->add_option("--batch", forward.batch, "samples per forward pass (default 16)")->check(CLI::PositiveNumber);

  CLI11_PARSE(app, argc, argv);

  const std::string name = app.get_subcommands().front()->get_name();
  try {
    dvs::ThreadPool::default_threads();  // a bad DVS_THREADS is an error before any work starts
    if (t->parsed()) {
      if (!train.resume_dir.empty()) {
        // Any other setting would be ignored silently: refuse it, naming it.
        for (const CLI::Option* o : {o_out, o_config, o_model, o_map, o_train, o_val, o_ppc, o_sexp, o_batch, o_lr, o_eps, o_noaug, o_cell,
                                     o_sparsify, o_mix, o_vs, o_valcell, o_noref, o_prior, o_prule, o_pcell, o_seed, o_threads, o_field, o_cols, o_keep})
          if (o->count() > 0)
            dvs::fail("dvs train", "--resume takes its settings from the run folder; give only --epochs and --lr-decay, not " +
                                       o->get_name());
        train.resume_epochs = o_epochs->count() > 0 ? tc.epochs : 0;
        train.resume_lr_decay = o_decay->count() > 0 ? tc.lr_decay : 0.0;
        if (o_decay->count() > 0 && !(tc.lr_decay > 0.0 && tc.lr_decay <= 1.0))
          dvs::fail("--lr-decay", "must lie in (0, 1], got " + std::to_string(tc.lr_decay));
        return run_train(train);
      }
      // Precedence: defaults < --config file < flags. Flags were parsed into `tc` already, so
      // keep their values, load the file, and put the flags back on top.
      if (train_prior == "tune") {
        tc.prior_exponent = -1.0;
      } else {
        tc.prior_exponent = parse_exponent("--prior-exponent", train_prior);
      }
      const dvs::TrainConfig from_flags = tc;
      if (!config_file.empty()) {
        tc = dvs::TrainConfig{};
        dvs::update_from_json_file(tc, config_file);
        const auto keep = [](CLI::Option* o, auto& field, const auto& value) {
          if (o->count() > 0) field = value;
        };
        keep(o_map, tc.class_map, from_flags.class_map);
        keep(o_train, tc.train_files, from_flags.train_files);
        keep(o_val, tc.val_files, from_flags.val_files);
        keep(o_epochs, tc.epochs, from_flags.epochs);
        keep(o_ppc, tc.points_per_class, from_flags.points_per_class);
        keep(o_sexp, tc.sampling_exponent, from_flags.sampling_exponent);
        keep(o_batch, tc.batch_size, from_flags.batch_size);
        keep(o_lr, tc.learning_rate, from_flags.learning_rate);
        keep(o_eps, tc.adam_epsilon, from_flags.adam_epsilon);
        keep(o_decay, tc.lr_decay, from_flags.lr_decay);
        keep(o_cell, tc.subsample_cell, from_flags.subsample_cell);
        keep(o_valcell, tc.val_cell, from_flags.val_cell);
        keep(o_prior, tc.prior_exponent, from_flags.prior_exponent);
        keep(o_prule, tc.prior_rule, from_flags.prior_rule);
        keep(o_pcell, tc.prior_cell, from_flags.prior_cell);
        keep(o_seed, tc.seed, from_flags.seed);
        keep(o_threads, tc.threads, from_flags.threads);
        keep(o_field, tc.label_field, from_flags.label_field);
        keep(o_cols, tc.columns, from_flags.columns);
        if (o_model->count() > 0 || tc.model.empty()) tc.model = model_type_from_name(train_model);
      } else {
        tc.model = model_type_from_name(train_model);
      }
      if (o_noaug->count() > 0) tc.augment = false;
      if (o_sparsify->count() > 0) {
        if (o_noaug->count() > 0) dvs::fail("--sparsify", "is an augmentation; --no-augment switches them all off");
        if (!(sparsify_min_keep > 0.0 && sparsify_min_keep <= 1.0))
          dvs::fail("--sparsify", "the least share kept must lie in (0, 1], got " + format_weights({sparsify_min_keep}));
        tc.augmentation.sparsify = true;
        tc.augmentation.sparsify_min_keep = sparsify_min_keep;
      }
      if (o_mix->count() > 0) {
        if (o_noaug->count() > 0) dvs::fail("--mix", "is an augmentation; --no-augment switches them all off");
        if (!(mix_probability > 0.0 && mix_probability <= 1.0))
          dvs::fail("--mix", "the probability must lie in (0, 1], got " + format_weights({mix_probability}));
        tc.augmentation.mix_probability = mix_probability;
      }
      if (o_keep->count() > 0) tc.keep_activations = true;
      if (o_noref->count() > 0) tc.val_refine = false;
      if (o_vs->count() > 0) tc.voxel_sizes = voxel_sizes;
      if (train.out_dir.empty()) dvs::fail("dvs train", "--out RUN/ is required (or --resume RUN/)");
      tc.check();
      for (const auto& f : tc.train_files)
        if (!std::ifstream(f)) dvs::fail(f, "cannot open");
      for (const auto& f : tc.val_files)
        if (!std::ifstream(f)) dvs::fail(f, "cannot open");
      return run_train(train);
    }
    if (c->parsed()) {
      const dvs::index_t views = classify.config.views;
      if (views != 1 && views != 2 && views != 4 && views != 8)
        dvs::fail("--views", "expected 1, 2, 4 or 8, got " + std::to_string(views));
      if (!classify.config.class_weights.empty() && classify_exponent >= 0.0)
        dvs::fail("--prior-exponent", "give it or --class-weights, not both");
      if (classify_adapt) {
        if (!classify.config.class_weights.empty()) dvs::fail("--adapt-priors", "give it or --class-weights, not both");
        if (!classify_priors_from.empty()) dvs::fail("--adapt-priors", "give it or --priors-from, not both");
        classify.config.adapt_prior_exponent = classify_exponent >= 0.0 ? classify_exponent : 1.0;
        classify.prior_exponent = 0.0;  // not the checkpoint's recorded correction as well
      } else if (!classify_priors_from.empty()) {
        if (!classify.config.class_weights.empty()) dvs::fail("--priors-from", "give it or --class-weights, not both");
        if (classify_exponent < 0.0) dvs::fail("--priors-from", "needs --prior-exponent (a number >= 0)");
        if (classify.class_map.empty()) dvs::fail("--priors-from", "needs --class-map to map the files' labels to classes");
        classify.config.class_weights =
            weights_from_priors(classify_priors_from, classify.read, dvs::resolve_class_map(classify.class_map), classify_exponent);
        std::printf("class weights: %s\n", format_weights(classify.config.class_weights).c_str());
      } else {
        classify.prior_exponent = classify_exponent;
      }
      if (no_refine) {
        classify.config.refine_cells.clear();
      } else if (cell_option->count() > 0 && refine_option->count() == 0) {
        std::erase_if(classify.config.refine_cells, [&](double r) { return classify.config.cell <= 0.0 || r >= classify.config.cell; });
      }
      double coarser = classify.config.cell;  // 0: the checkpoint's finest voxel size, checked later
      for (const double r : classify.config.refine_cells) {
        if (!(r > 0.0) || (coarser > 0.0 && !(r < coarser)))
          dvs::fail("--refine", "each cell must be positive and finer than the one before it, got " + format_weights({r}) +
                                    " m after " + (coarser > 0.0 ? format_weights({coarser}) + " m" : "the finest voxel size"));
        coarser = r;
      }
      // Refuse outputs that cannot be written before the long classification.
      for (const std::string* path : {&classify.output, &classify.png, &classify.profile}) {
        if (path->empty()) continue;
        const std::filesystem::path folder = std::filesystem::absolute(*path).parent_path();
        if (!std::filesystem::is_directory(folder)) dvs::fail(*path, "its folder " + folder.string() + " does not exist");
      }
      return run_classify(classify);
    }
    if (!t->parsed() && !c->parsed()) Ranks::get().require_alone(name);
    if (e->parsed()) return run_eval(eval);
    if (sm->parsed()) return run_smooth(smooth);
    if (rw->parsed()) return run_reweight(reweight);
    if (av->parsed()) return run_average(average);
    if (ps->parsed()) {
      if (shift_no_adapt) shift.adapt_exponents.clear();
      return run_prior_shift(shift);
    }
    if (i->parsed()) return run_info(info_path, info_read);
    if (s->parsed()) return run_synth(synth_seed, synth_small, synth_length, synth_out);
    if (p->parsed()) return run_plot(plot_runs, plot_column, plot_out);
    if (f->parsed()) return run_forward(forward);
  } catch (const std::exception& ex) {
    std::fflush(stdout);
    if (::isatty(STDERR_FILENO) == 1) std::fputs("\n", stderr);  // end a progress bar's line
    Ranks& ranks = Ranks::get();
    const std::string where =
        ranks.size() > 1 ? " (rank " + std::to_string(ranks.rank()) + " of " + std::to_string(ranks.size()) + ")" : "";
    std::fprintf(stderr, "dvs %s%s: %s\n", name.c_str(), where.c_str(), one_line(ex.what()).c_str());
    std::fflush(stderr);
    if (ranks.size() > 1) ranks.abort(1);  // the other ranks may be waiting for this one
    return 1;
  }
  return 0;
}
