// dvs train, dvs classify and dvs forward: the only translation unit that instantiates the ready-made models
// (with_model; each once, whatever the class count), since each costs compile time.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

#include <unistd.h>

#include <nlohmann/json.hpp>

#include "class_colours.hpp"
#include "commands.hpp"
#include "dvs/core/scoped_seconds.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/io/atomic_file.hpp"
#include "dvs/io/npy.hpp"
#include "dvs/io/ply_copy.hpp"
#include "dvs/io/write_cloud.hpp"
#include "dvs/net/checkpoint.hpp"
#include "dvs/pipeline/model_dispatch.hpp"
#include "dvs/pipeline/out_of_core.hpp"
#include "dvs/pipeline/prior_choice.hpp"
#include "dvs/pipeline/prior_tuning.hpp"
#include "dvs/pipeline/train_network.hpp"
#include "png_file.hpp"
#include "progress_bar.hpp"
#include "ranks.hpp"

namespace dvs_cli {

std::string model_type_from_name(const std::string& name) {
  if (name == "ms3" || name == "MS3_DVS") return "MS3_DVS";
  if (name == "ms1" || name == "MS1_DVS") return "MS1_DVS";
  if (name == "voxnet" || name == "VoxNet") return "VoxNet";
  dvs::fail("--model", "unknown model '" + name + "' (expected ms3, ms1 or voxnet)");
}

namespace {

std::string epoch_line(const dvs::EpochRecord& r, dvs::index_t epochs) {
  char buf[256];
  std::snprintf(buf, sizeof buf, "epoch %lld/%lld  loss %.4f  train acc %.3f", static_cast<long long>(r.epoch),
                static_cast<long long>(epochs), r.loss, r.train_accuracy);
  std::string s = buf;
  if (!std::isnan(r.val_miou)) {
    std::snprintf(buf, sizeof buf, "  val OA %.3f  mIoU %.3f", r.val_oa, r.val_miou);
    s += buf;
  }
  std::snprintf(buf, sizeof buf, "  (%.1f s, %.2f samples/s)", r.seconds, r.samples_per_second);
  return s + buf;
}

template <class Arch>
int train(const TrainCommand& command, const dvs::TrainConfig& config) {
  const Ranks& ranks = Ranks::get();
  dvs::TrainHooks hooks;
  if (command.stop_after > 0) hooks.stop_after_epoch = [&](dvs::index_t e) { return e >= command.stop_after; };
  if (!ranks.leader()) {  // rank 0 reports for all
    if (command.resume_dir.empty())
      dvs::train_network<Arch>(config, command.out_dir, hooks, ranks.reduction());
    else
      dvs::resume_training<Arch>(command.resume_dir, hooks, command.resume_epochs, command.resume_lr_decay, ranks.reduction());
    return 0;
  }
  if (ranks.size() > 1)
    std::fprintf(stderr, "training over %d MPI ranks: each takes %lld or %lld samples of every batch of %lld\n", ranks.size(),
                 static_cast<long long>(config.batch_size / ranks.size()),
                 static_cast<long long>((config.batch_size + ranks.size() - 1) / ranks.size()),
                 static_cast<long long>(config.batch_size));
  ProgressBar bar("epoch", "samples");
  dvs::index_t bar_epoch = 0;
  ProgressBar val_bar("  validation", "centres");
  dvs::index_t total_epochs = config.epochs;  // a resume with --epochs raises it: follow the trainer's
  hooks.on_message = [](const std::string& m) { std::fprintf(stderr, "%s\n", m.c_str()); };
  hooks.on_batch = [&](const dvs::TrainProgress& p) {
    if (p.epoch != bar_epoch) {
      bar.restart("epoch " + std::to_string(p.epoch) + "/" + std::to_string(p.epochs));
      bar_epoch = p.epoch;
      total_epochs = p.epochs;
    }
    char extra[64];
    std::snprintf(extra, sizeof extra, "  loss %.4f", p.loss);
    bar.update(p.samples_done, p.samples, extra);
  };
  // A validation's total grows as its refine passes add centres, so a new validation is told by
  // its count starting again, not by the count reaching the total (the rate would restart at
  // each refine pass with the centres before it counted in).
  dvs::index_t val_done = -1;
  hooks.on_validation = [&](dvs::index_t done, dvs::index_t total) {
    if (val_done < 0 || done < val_done) val_bar.restart("  validation");
    val_done = done;
    val_bar.update(done, total);
  };
  hooks.on_epoch = [&](const dvs::EpochRecord& r) { std::printf("%s\n", epoch_line(r, total_epochs).c_str()), std::fflush(stdout); };
  const dvs::TrainResult result = command.resume_dir.empty()
                                      ? dvs::train_network<Arch>(config, command.out_dir, hooks, ranks.reduction())
                                      : dvs::resume_training<Arch>(command.resume_dir, hooks, command.resume_epochs,
                                                                   command.resume_lr_decay, ranks.reduction());
  const std::string& run = command.resume_dir.empty() ? command.out_dir : command.resume_dir;
  std::printf("%s after %lld epoch(s); best epoch %lld; run folder %s\n", result.finished ? "done" : "stopped",
              static_cast<long long>(result.epochs_done), static_cast<long long>(result.best_epoch), run.c_str());
  if (result.finished && result.prior_adapt_exponent >= 0.0)
    std::printf("prior correction recorded for dvs classify: the cloud's own class priors (EM) ^ %g; out of core: class "
                "frequencies ^ %g\n", result.prior_adapt_exponent, result.prior_exponent);
  else if (result.finished)
    std::printf("prior correction recorded for dvs classify: class frequencies of the training files ^ %g\n", result.prior_exponent);
  return 0;
}

using Clock = std::chrono::steady_clock;

/// Where dvs classify's time went (`--profile`, and the stderr summary): seconds per step, the
/// network's share of the wall time, and centres and points per second.
nlohmann::json classify_profile(const ClassifyCommand& command, const std::string& model, dvs::index_t points,
                                const dvs::Classification& result, double reading, double writing, double total) {
  const dvs::ClassifyTimings& t = result.timings;
  const double steps = reading + t.subsampling + t.gathering + t.voxelization + t.network + t.boundaries + t.transfer + writing;
  nlohmann::json seconds = {{"reading", reading},           {"subsampling", t.subsampling}, {"gathering", t.gathering},
                            {"voxelization", t.voxelization}, {"network", t.network},       {"boundaries", t.boundaries},
                            {"transfer", t.transfer},         {"writing", writing},         {"other", std::max(0.0, total - steps)},
                            {"total", total}};
  const auto rate = [](double count, double s) { return s > 0.0 ? nlohmann::json(count / s) : nlohmann::json(nullptr); };
  const auto centres = static_cast<double>(result.centres);
  return {{"input", command.input},
          {"model", model},
          {"points", points},
          {"centres", result.centres},
          {"refined_centres", result.refined_centres},
          {"tiles", result.tiles},
          {"views", command.config.views},
          {"batch_size", command.config.batch_size},
          {"threads", dvs::ThreadPool::global().size()},
          {"ranks", Ranks::get().size()},  // the seconds are rank 0's
          {"seconds", seconds},
          {"network_share", total > 0.0 ? t.network / total : 0.0},
          {"centres_per_second", rate(centres, total)},
          {"points_per_second", rate(static_cast<double>(points), total)},
          {"network_centres_per_second", rate(centres * static_cast<double>(command.config.views), t.network)}};
}

void print_classify_profile(const nlohmann::json& profile) {
  const auto& s = profile["seconds"];
  const double total = s["total"].get<double>();
  std::string line = "time:";
  for (const char* step : {"reading", "subsampling", "gathering", "voxelization", "network", "boundaries", "transfer",
                           "writing", "other"}) {
    char part[96];
    const double v = s[step].get<double>();
    std::snprintf(part, sizeof part, " %s %.2f s (%.1f %%),", step, v, total > 0.0 ? 100.0 * v / total : 0.0);
    line += part;
  }
  char tail[160];
  std::snprintf(tail, sizeof tail, " total %.2f s", total);
  std::fprintf(stderr, "%s%s\n", line.c_str(), tail);
  const auto number = [](const nlohmann::json& v) { return v.is_null() ? 0.0 : v.get<double>(); };
  std::fprintf(stderr, "speed: %.1f centres/s and %.0f points/s overall; the network alone %.1f centres/s (x views)\n",
               number(profile["centres_per_second"]), number(profile["points_per_second"]),
               number(profile["network_centres_per_second"]));
}

/// Turns the points of an input (all of them, or a chunk) into the classified output: input labels
/// become the attribute `label` (`input_label` when a `label` exists), an input `class` attribute
/// is dropped, the classes become the labels (written as `class`), `confidence` is added. Returns
/// the new fields (what a LAS output adds as extra bytes).
std::vector<std::string> make_classified(dvs::PointCloud& out, std::vector<std::int32_t> classes, std::vector<float> confidence) {
  std::vector<std::string> new_fields{"confidence"};
  if (out.has_labels()) {
    std::vector<float> truth(out.labels.begin(), out.labels.end());
    new_fields.insert(new_fields.begin(), out.find_attribute("label") ? "input_label" : "label");
    out.set_attribute(new_fields.front(), std::move(truth));
  }
  std::erase_if(out.attributes, [](const dvs::Attribute& a) { return a.name == "class"; });
  out.labels = std::move(classes);
  out.set_attribute("confidence", std::move(confidence));
  return new_fields;
}

/// Bytes per point the in-memory path of dvs classify needs at its peak (the cloud, its index
/// and the per-point results), to decide when a file is too large: 8,285,952 kB for 10^8 LAS
/// points (docs/scale.md, "Measured on 10^8 points").
constexpr double in_memory_bytes_per_point = 85.0;

/// Half of the machine's physical memory.
inline double default_memory_limit() {
  return 0.5 * static_cast<double>(::sysconf(_SC_PHYS_PAGES)) * static_cast<double>(::sysconf(_SC_PAGESIZE));
}

/// Why dvs classify takes the out-of-core path (empty: it does not).
std::string out_of_core_reason(const ClassifyCommand& command) {
  if (command.out_of_core) return "--out-of-core";
  if (!dvs::CloudChunkReader::supports(command.input, nullptr, command.read)) return {};
  const double limit = command.memory_limit > 0.0 ? command.memory_limit : default_memory_limit();
  // Points: from the header of a LAS or PLY file; a text file's, at least its size / 30 bytes a line.
  const dvs::CloudFormat format = dvs::cloud_format_of(command.input);
  double points = 0.0;
  if (format == dvs::CloudFormat::las)
    points = static_cast<double>(dvs::LasPointReader::open(command.input, command.read.label_field).size());
  else if (format == dvs::CloudFormat::ply)
    points = static_cast<double>(dvs::PlyPointReader::open(command.input).size());
  else
    points = static_cast<double>(std::filesystem::file_size(command.input)) / 30.0;
  const double need = in_memory_bytes_per_point * points;
  if (need <= limit) return {};
  char why[160];
  std::snprintf(why, sizeof why, "in memory it would take about %.1f GB, above the memory limit of %.1f GB", need / 1e9, limit / 1e9);
  return why;
}

/// The class priors EM estimated for the cloud, on stderr (nothing when none were adapted).
inline void report_adapted_priors(const std::vector<std::string>& class_names, const std::vector<double>& priors) {
  if (priors.empty()) return;
  std::fprintf(stderr, "adapted class priors:");
  for (std::size_t c = 0; c < priors.size(); ++c)
    std::fprintf(stderr, " %s %.4f%%", c < class_names.size() ? class_names[c].c_str() : "?", 100.0 * priors[c]);
  std::fprintf(stderr, "\n");
}

/// dvs classify on a file larger than memory: classify_out_of_core() through a work folder, then
/// the output streamed from the input and the results on disk.
template <class Arch>
int classify_out_of_core_command(const ClassifyCommand& command, dvs::Network<Arch>& net, const dvs::ClassifyConfig& config,
                                 const std::vector<std::uint8_t>& codes, const std::string& why) {
  namespace fs = std::filesystem;
  const auto started = Clock::now();
  const Ranks& ranks = Ranks::get();
  const bool leader = ranks.leader();
  using dvs::CloudFormat;
  if (command.probabilities) dvs::fail("--probabilities", "is not available out of core (" + why + ")");
  if (!command.png.empty()) dvs::fail("--png", "is not available out of core (" + why + "); render the classified file instead");
  if (command.colour) dvs::fail("--colour", "is not available out of core (" + why + ")");
  const CloudFormat format = dvs::cloud_format_of(command.input) == CloudFormat::oakland ? CloudFormat::text
                                                                                         : dvs::cloud_format_of(command.input);
  if (dvs::cloud_format_of(command.output) != format ||
      (format != CloudFormat::las && format != CloudFormat::ply && format != CloudFormat::text))
    dvs::fail(command.output, "out of core (" + why + "), dvs classify writes a LAS input's classification as LAS, a "
                              "binary PLY input's as PLY and a text input's as text only; give such an output, or classify in memory");
  dvs::OutOfCoreConfig ooc;
  ooc.work_dir = command.work_dir.empty() ? command.output + ".dvs-work" : command.work_dir;
  ooc.read = command.read;
  const double limit = command.memory_limit > 0.0 ? command.memory_limit : default_memory_limit();
  ooc.spill_buffer_bytes = static_cast<std::size_t>(std::clamp(limit / 8.0, 1e6, 1e9));
  // A tile and its margin (taken as twice the tile) are classified in memory, as the in-memory path would.
  ooc.max_tile_points = std::max<dvs::index_t>(1000, static_cast<dvs::index_t>(limit / (2.0 * in_memory_bytes_per_point)));
  std::error_code ec;
  ooc.job_key = fs::absolute(command.checkpoint).string() + " " + std::to_string(fs::file_size(command.checkpoint, ec)) + " " +
                std::to_string(fs::last_write_time(command.checkpoint, ec).time_since_epoch().count());
  if (leader)
    std::fprintf(stderr, "classifying %s out of core (%s); work folder %s\n", command.input.c_str(), why.c_str(),
                 ooc.work_dir.c_str());
  std::optional<ProgressBar> bar;
  std::string stage;
  const auto progress = [&](const std::string& s, dvs::index_t done, dvs::index_t total) {
    if (!leader) return;
    if (s != stage) bar.emplace(stage = s, s.starts_with("pass") || s == "priors" ? "tiles" : s == "merge" ? "points" : "bytes");
    bar->update(done, total);
  };
  const dvs::OutOfCoreResult r = dvs::classify_out_of_core(net, command.input, config, ooc, progress);
  if (!leader) return 0;
  if (ranks.size() > 1)
    std::fprintf(stderr, "rank 0 ran %lld of the %lld tile passes over %d ranks\n", static_cast<long long>(r.tile_passes),
                 static_cast<long long>(r.tiles * static_cast<dvs::index_t>(1 + config.refine_cells.size())), ranks.size());
  if (r.resumed > 0)
    std::fprintf(stderr, "resumed: %lld tile pass(es) were done in %s before\n", static_cast<long long>(r.resumed), ooc.work_dir.c_str());
  std::fprintf(stderr, "classified %lld centres (%lld of them refining %lld point labels) in %lld tiles of %g m; labelled %lld points\n",
               static_cast<long long>(r.centres), static_cast<long long>(r.refined_centres), static_cast<long long>(r.refined_points),
               static_cast<long long>(r.tiles), r.tile_size, static_cast<long long>(r.points));
  report_adapted_priors(net.info().class_names, r.adapted_priors);

  const dvs::index_t classes = net.num_classes();
  dvs::OutOfCoreResults results(r.results_path);
  std::vector<long long> histogram(static_cast<std::size_t>(classes), 0);
  double writing = 0.0;
  std::optional<dvs::ScopedSeconds> timer(std::in_place, writing);
  ProgressBar write_bar("writing", "points");
  const auto report_written = [&](std::size_t begin, std::size_t end) {
    if (begin % (std::size_t{1} << 20) < end - begin || end == static_cast<std::size_t>(r.points))
      write_bar.update(static_cast<long long>(end), static_cast<long long>(r.points));
  };
  if (format == CloudFormat::text) {
    // The in-memory path's lines (write_cloud's text writer), from the input read again in chunks.
    dvs::CsvWriteOptions options;
    options.delimiter = dvs::detail::lower_extension(command.output) == ".csv" ? ',' : ' ';
    options.label_field = "class";
    dvs::CsvPointWriter writer(command.output, options);
    dvs::CloudChunkReader input = dvs::CloudChunkReader::open(command.input, command.read);
    dvs::PointCloud chunk;
    std::vector<std::int32_t> block_classes;
    std::vector<float> block_confidence;
    std::size_t begin = 0;
    while (const dvs::index_t n = input.read(chunk, dvs::index_t{1} << 16)) {
      block_classes.resize(static_cast<std::size_t>(n));
      block_confidence.resize(static_cast<std::size_t>(n));
      results.read(static_cast<dvs::index_t>(begin), block_classes, block_confidence);
      for (const std::int32_t c : block_classes)
        if (c >= 0 && c < classes) ++histogram[static_cast<std::size_t>(c)];
      make_classified(chunk, block_classes, block_confidence);
      writer.write(chunk);
      report_written(begin, begin + static_cast<std::size_t>(n));
      begin += static_cast<std::size_t>(n);
    }
    if (begin != static_cast<std::size_t>(r.points))
      dvs::fail(command.input, "changed while it was classified (" + std::to_string(begin) + " points now, " +
                                   std::to_string(r.points) + " before)");
    writer.commit();
  } else if (format == CloudFormat::ply) {
    dvs::write_classified_ply(command.input, command.output, classes,
                              [&](std::size_t begin, std::size_t end, std::span<std::int32_t> block, std::span<float> confidence) {
                                results.read(static_cast<dvs::index_t>(begin), block, confidence);
                                for (const std::int32_t c : block)
                                  if (c >= 0 && c < classes) ++histogram[static_cast<std::size_t>(c)];
                                report_written(begin, end);
                              });
  } else {
    // The fields of the in-memory path's LAS copy: dvs_class, the input labels, confidence.
    dvs::LasPointReader labels = dvs::LasPointReader::open(command.input, command.read.label_field);
    dvs::PointCloud chunk;
    labels.read(chunk, 1);
    const std::string label_name = chunk.find_attribute("label") != nullptr ? "input_label" : "label";
    labels = dvs::LasPointReader::open(command.input, command.read.label_field);
    std::vector<std::string> names{"dvs_class"};
    std::vector<dvs::LasExtraColumn> columns{
        {"dvs_class", codes.size() <= 256 ? dvs::LasType::uint8 : dvs::LasType::uint16, "dvs class index", {}}};
    for (const std::string& field : {label_name, std::string("confidence")}) {
      names.push_back(dvs::las_dimension_name(field, names));
      columns.push_back({names.back(), dvs::LasType::float32, "", {}});
    }
    std::vector<std::int32_t> block_classes;
    std::vector<float> block_confidence;
    dvs::write_classified_las(command.input, command.output, columns,
                              [&](std::size_t begin, std::size_t end, std::span<std::uint8_t> block, std::vector<std::vector<float>>& values) {
                                const std::size_t n = end - begin;
                                block_classes.resize(n);
                                block_confidence.resize(n);
                                results.read(static_cast<dvs::index_t>(begin), block_classes, block_confidence);
                                labels.read(chunk, static_cast<dvs::index_t>(n));
                                for (std::size_t i = 0; i < n; ++i) {
                                  const std::int32_t c = block_classes[i];
                                  if (c < 0 || c >= static_cast<std::int32_t>(codes.size()))
                                    dvs::fail(r.results_path, "holds class " + std::to_string(c) + " for point " + std::to_string(begin + i));
                                  block[i] = codes[static_cast<std::size_t>(c)];
                                  values[0][i] = static_cast<float>(c);
                                  values[1][i] = static_cast<float>(chunk.labels[i]);
                                  values[2][i] = block_confidence[i];
                                  ++histogram[static_cast<std::size_t>(c)];
                                }
                                report_written(begin, end);
                              });
  }
  timer.reset();
  std::fprintf(stderr, "wrote %s\n", command.output.c_str());
  dvs::remove_out_of_core_work(ooc.work_dir);
  const dvs::OutOfCoreTimings& t = r.timings;
  const double total = std::chrono::duration<double>(Clock::now() - started).count();
  const double passes = t.total - t.reading - t.spilling - t.merging;
  std::fprintf(stderr,
               "time: reading %.1f s, spilling %.1f s, classifying %.1f s (loading tiles %.1f s, network %.1f s), merging %.1f s, "
               "writing %.1f s; total %.1f s, %.0f points/s\n",
               t.reading, t.spilling, passes, t.loading, t.classify.network, t.merging, writing, total,
               total > 0.0 ? static_cast<double>(r.points) / total : 0.0);
  for (dvs::index_t c = 0; c < classes; ++c) {
    const auto& names_of = net.info().class_names;
    const std::string name = c < static_cast<dvs::index_t>(names_of.size()) ? names_of[static_cast<std::size_t>(c)] : "class_" + std::to_string(c);
    std::printf("  %-20s %12lld  %6.2f%%\n", name.c_str(), histogram[static_cast<std::size_t>(c)],
                100.0 * static_cast<double>(histogram[static_cast<std::size_t>(c)]) / static_cast<double>(r.points));
  }
  return 0;
}

template <class Arch>
int classify(const ClassifyCommand& command, const dvs::SafetensorsFile& file) {
  const auto started = Clock::now();
  // Over MPI ranks every rank reads the cloud and classifies its share of the tiles; rank 0
  // reports and writes the result, which every rank then holds.
  const Ranks& ranks = Ranks::get();
  const auto report = [&](const char* format, auto... values) {
    if (ranks.leader()) std::fprintf(stderr, format, values...);
  };
  dvs::Network<Arch> net = dvs::load_network<Arch>(file);
  const dvs::index_t classes = net.num_classes();
  const auto colours = class_colours(net.info().class_names, classes, command.class_map);

  dvs::ClassifyConfig config = command.config;
  config.keep_probabilities = command.probabilities;
  config.across = ranks.reduction();
  const std::string why_out_of_core = out_of_core_reason(command);
  const dvs::ModelInfo& info = net.info();
  if (config.adapt_prior_exponent >= 0.0) {
    report("prior correction: the cloud's own class priors (EM after the coarse pass) ^ %g\n", config.adapt_prior_exponent);
  } else if (config.class_weights.empty() && command.prior_exponent < 0.0 && info.prior_adapt_exponent >= 0.0) {
    dvs::use_recorded_prior(info, config);
    report("prior correction: the cloud's own class priors (EM after the coarse pass) ^ %g (chosen when the model was "
           "trained; --prior-exponent A: the training files' f^A instead, 0: off)\n", config.adapt_prior_exponent);
  } else if (config.class_weights.empty()) {
    if (command.prior_exponent > 0.0 && info.class_frequencies.empty())
      dvs::fail("--prior-exponent", command.checkpoint + " records no class frequencies of its training files; give them "
                                    "with --priors-from");
    config.class_weights = dvs::recorded_prior_weights(info, command.prior_exponent);
    const double a = command.prior_exponent >= 0.0 ? command.prior_exponent : info.prior_exponent;
    if (!config.class_weights.empty())
      report("prior correction: class frequencies of the training files ^ %g%s\n", a,
             command.prior_exponent >= 0.0 ? "" : " (chosen when the model was trained; --prior-exponent 0: off)");
    else if (command.prior_exponent == 0.0)
      report("%s", "prior correction: off (--prior-exponent 0)\n");
    else if (info.class_frequencies.empty() || info.prior_exponent < 0.0)
      report("%s", "prior correction: none (the checkpoint records none; see --priors-from)\n");
    else
      report("%s", "prior correction: none (exponent 0 was chosen when the model was trained)\n");
  }
  const auto map = command.class_map.empty() ? nullptr : std::make_unique<dvs::ClassMap>(dvs::resolve_class_map(command.class_map));
  const auto codes = dvs::model_asprs_codes(net.info().asprs_codes, net.info().class_names, classes, map.get());
  if (!why_out_of_core.empty()) return classify_out_of_core_command(command, net, config, codes, why_out_of_core);

  report("reading %s\n", command.input.c_str());
  double reading = 0.0, writing = 0.0;
  std::optional<dvs::ScopedSeconds> timer(std::in_place, reading);
  dvs::PointCloud cloud = dvs::read_cloud(command.input, command.read);
  if (cloud.empty()) dvs::fail(command.input, "has no point");
  cloud.choose_offset();
  timer.reset();
  const dvs::index_t points = cloud.size();
  ProgressBar bar(ranks.size() > 1 ? "classifying (rank 0's share)" : "classifying", "centres");
  if (ranks.size() > 1) report("classifying over %d MPI ranks, the tiles dealt out by their centres\n", ranks.size());
  const dvs::Classification result = dvs::classify_cloud(net, cloud, config, [&](dvs::index_t done, dvs::index_t total) {
    if (ranks.leader()) bar.update(done, total);
  });
  if (!ranks.leader()) return 0;
  std::fprintf(stderr, "classified %lld centres in %lld tile(s); labelled %lld points\n",
               static_cast<long long>(result.centres), static_cast<long long>(result.tiles),
               static_cast<long long>(cloud.size()));
  if (!config.refine_cells.empty())
    std::fprintf(stderr, "refined: %lld point labels made again near class boundaries, from %lld of the centres\n",
                 static_cast<long long>(result.refined_points), static_cast<long long>(result.refined_centres));
  report_adapted_priors(net.info().class_names, result.adapted_priors);

  // The output keeps every input attribute; input labels become the attribute `label` (or
  // `input_label`), the prediction is the integer field `class`.
  dvs::PointCloud out = std::move(cloud);
  std::vector<std::string> new_fields = make_classified(out, result.classes, result.confidence);
  const auto class_name = [&](dvs::index_t c) {
    return c < static_cast<dvs::index_t>(net.info().class_names.size()) ? net.info().class_names[static_cast<std::size_t>(c)]
                                                                          : "class_" + std::to_string(c);
  };
  if (command.probabilities)
    for (dvs::index_t c = 0; c < classes; ++c) {
      std::vector<float> column(out.labels.size());
      for (std::size_t i = 0; i < column.size(); ++i)
        column[i] = result.probabilities[i * static_cast<std::size_t>(classes) + static_cast<std::size_t>(c)];
      out.set_attribute(probability_field(class_name(c)), std::move(column));
      new_fields.push_back(probability_field(class_name(c)));
    }
  if (command.colour) set_class_colours(out, colours);
  dvs::WriteOptions options;
  options.label_field = "class";
  timer.emplace(writing);
  dvs::write_classified_cloud(command.input, command.output, out, codes, new_fields, options);
  std::fprintf(stderr, "wrote %s\n", command.output.c_str());
  if (!command.png.empty()) {
    write_png(command.png, dvs::render_classified_top_view(out, out.labels, colours, net.info().class_names));
    std::fprintf(stderr, "wrote %s\n", command.png.c_str());
  }
  timer.reset();
  const nlohmann::json profile = classify_profile(command, net.info().model_type, points, result, reading, writing,
                                                  std::chrono::duration<double>(Clock::now() - started).count());
  print_classify_profile(profile);
  if (!command.profile.empty()) {
    dvs::AtomicFile f(command.profile);
    f.write(profile.dump(2) + "\n");
    f.commit();
    std::fprintf(stderr, "wrote %s\n", command.profile.c_str());
  }
  std::vector<long long> histogram(classes, 0);
  for (const auto c : out.labels) ++histogram[static_cast<std::size_t>(c)];
  for (dvs::index_t c = 0; c < classes; ++c) {
    const std::string name = class_name(c);
    std::printf("  %-20s %12lld  %6.2f%%\n", name.c_str(), histogram[static_cast<std::size_t>(c)],
                100.0 * static_cast<double>(histogram[static_cast<std::size_t>(c)]) / static_cast<double>(out.size()));
  }
  return 0;
}

/// Grids (N, K, n, n, n), or (N, n, n, n) for one scale, uint8 or float32, axes x, y, z as
/// PyTorch's D, H, W; logits (N, classes) as float32 NPY.
template <class Arch>
int forward(const ForwardCommand& command, const dvs::SafetensorsFile& file, const dvs::NpyArray& grids) {
  using Net = dvs::Network<Arch>;
  constexpr dvs::index_t scales = Net::num_scales, n = Arch::in_shape::depth, voxels = Net::sample_size;
  static_assert(Arch::in_shape::channels == 1, "dvs forward reads one input channel");
  const auto& s = grids.shape;
  const bool five = s.size() == 5 && s[1] == scales && s[2] == n && s[3] == n && s[4] == n;
  const bool four = scales == 1 && s.size() == 4 && s[1] == n && s[2] == n && s[3] == n;
  const std::string side = std::to_string(n);
  if (!five && !four)
    dvs::fail(command.grids, "grids have shape " + dvs::shape_text(s) + ", the model needs (N, " + std::to_string(scales) +
                                 ", " + side + ", " + side + ", " + side + ")");
  if (grids.dtype != dvs::NpyDtype::u1 && grids.dtype != dvs::NpyDtype::f4)
    dvs::fail(command.grids, "grids must be uint8 or float32, not " + std::string(dvs::npy_dtype_name(grids.dtype)));
  Net net = dvs::load_network<Arch>(file);
  const dvs::index_t classes = net.num_classes();
  const dvs::index_t total = s[0];
  const std::vector<float> values = grids.to_float();
  std::vector<float> logits(static_cast<std::size_t>(total * classes));
  std::vector<float> chunk;
  for (dvs::index_t first = 0; first < total; first += command.batch) {
    const dvs::index_t count = std::min(command.batch, total - first);
    chunk.resize(static_cast<std::size_t>(scales * count * voxels));
    // (N, K, voxels) -> the network's scale-major [K][count][voxels]
    for (dvs::index_t b = 0; b < count; ++b)
      for (dvs::index_t k = 0; k < scales; ++k)
        std::copy_n(values.begin() + ((first + b) * scales + k) * voxels, voxels, chunk.begin() + (k * count + b) * voxels);
    const float* out = net.forward(chunk.data(), count, dvs::Mode::eval);
    std::copy_n(out, count * classes, logits.begin() + first * classes);
  }
  dvs::write_npy<float>(command.output, logits, {total, classes});
  std::fprintf(stderr, "wrote %s: logits of %lld sample(s), %lld classes\n", command.output.c_str(),
               static_cast<long long>(total), static_cast<long long>(classes));
  return 0;
}

/// The one place with_model() is used: `job` is called with the compile-time architecture.
template <class Job>
int dispatch(const std::string& model_type, Job&& job) {
  int status = 1;
  dvs::with_model(model_type, [&]<class Arch>(std::type_identity<Arch>) { status = job.template operator()<Arch>(); });
  return status;
}

enum class Kind { train, classify, forward };

int run(Kind kind, const TrainCommand* t, const ClassifyCommand* c, const ForwardCommand* f = nullptr) {
  std::string model;
  dvs::TrainConfig config;
  std::unique_ptr<dvs::SafetensorsFile> file;
  std::unique_ptr<dvs::NpyArray> grids;
  if (kind == Kind::train) {
    config = t->resume_dir.empty() ? t->config : dvs::read_run_config(t->resume_dir);
    model = config.model;
  } else {
    file = std::make_unique<dvs::SafetensorsFile>(dvs::SafetensorsFile::read(kind == Kind::classify ? c->checkpoint : f->checkpoint));
    model = dvs::read_model_info(*file).model_type;
    if (kind == Kind::forward) grids = std::make_unique<dvs::NpyArray>(dvs::read_npy(f->grids));
  }
  return dispatch(model, [&]<class Arch>() {
    // Every branch is instantiated for every model (one with_model use keeps compile time down).
    switch (kind) {
      case Kind::train: return train<Arch>(*t, config);
      case Kind::classify: return classify<Arch>(*c, *file);
      case Kind::forward: return forward<Arch>(*f, *file, *grids);
    }
    return 1;
  });
}

}  // namespace

int run_train(const TrainCommand& command) {
  if (command.resume_dir.empty() && command.out_dir.empty()) dvs::fail("dvs train", "--out RUN/ is required");
  return run(Kind::train, &command, nullptr);
}

int run_classify(const ClassifyCommand& command) {
  // Refuse an unwritable output format before the long classification.
  const auto format = dvs::cloud_format_of(command.output);
  using dvs::CloudFormat;
  if (format != CloudFormat::ply && format != CloudFormat::las && format != CloudFormat::text && format != CloudFormat::kitti)
    dvs::fail(command.output, "cannot write this extension; expected .ply .las .csv .txt .xyz .pts or .bin");
  return run(Kind::classify, nullptr, &command);
}

int run_forward(const ForwardCommand& command) {
  if (dvs::cloud_format_of(command.output) != dvs::CloudFormat::npy) dvs::fail(command.output, "logits are written as .npy");
  return run(Kind::forward, nullptr, nullptr, &command);
}

}  // namespace dvs_cli
