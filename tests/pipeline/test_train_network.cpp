#include <doctest/doctest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "dvs/io/write_cloud.hpp"
#include "dvs/pipeline/train_network.hpp"
#include "support/program_run.hpp"
#include "tiny_street.hpp"

using dvs_test::TinyStreetNet;

namespace {

using dvs::test::slurp;

/// Two tiny streets written once as PLY files, and a config with a tiny budget.
dvs::TrainConfig tiny_config() {
  static const std::string folder = [] {
    const std::string f = dvs_test::fresh_folder("streets");
    dvs::write_cloud(f + "/train.ply", dvs_test::tiny_street(11, 10.0));
    dvs::write_cloud(f + "/val.ply", dvs_test::tiny_street(12, 10.0));
    return f;
  }();
  dvs::TrainConfig c;
  c.model = "MSK_DVS";
  c.train_files = {folder + "/train.ply"};
  c.val_files = {folder + "/val.ply"};
  c.epochs = 3;
  c.points_per_class = 6;
  c.batch_size = 8;
  c.voxel_sizes = {0.1, 0.25};
  c.val_cell = 1.0;
  c.subsample_cell = 0.05;
  c.lr_decay = 0.9;
  c.seed = 5;
  c.threads = 2;
  return c;
}

/// The classification a training run makes at `cell`: its input cell, threads and batch size,
/// ClassifyConfig's default refinement.
dvs::ClassifyConfig classify_config_like(const dvs::TrainConfig& config, double cell) {
  dvs::ClassifyConfig cc;
  cc.cell = cell;
  cc.input_cell = config.subsample_cell;
  cc.threads = config.threads;
  cc.batch_size = config.batch_size;
  return cc;
}

}  // namespace

TEST_CASE("train_network writes a complete run folder and its metrics") {
  const std::string run = dvs_test::fresh_folder("run_full");
  const dvs::TrainConfig config = tiny_config();
  dvs::index_t batches = 0, epochs_seen = 0;
  dvs::TrainHooks hooks;
  hooks.on_batch = [&](const dvs::TrainProgress& p) {
    ++batches;
    CHECK(p.samples_done <= p.samples);
    CHECK(p.epochs == 3);
  };
  hooks.on_epoch = [&](const dvs::EpochRecord& r) { CHECK(r.epoch == ++epochs_seen); };
  const dvs::TrainResult result = dvs::train_network<TinyStreetNet>(config, run, hooks);
  CHECK(result.finished);
  CHECK(result.epochs_done == 3);
  CHECK(epochs_seen == 3);
  CHECK(batches >= 3 * 2);  // a 10 m street lacks some classes, so epochs are short
  CHECK(batches % 3 == 0);
  for (const char* f : {"config.json", "class_map.csv", "last.safetensors", "last.optimizer.safetensors",
                        "best.safetensors", "metrics.csv", "state.json"})
    CHECK_MESSAGE(std::filesystem::exists(run + "/" + f), f);
  const auto& h = result.history;
  REQUIRE(h.size() == 3);
  CHECK(h[0].learning_rate == doctest::Approx(1e-3));
  CHECK(h[2].learning_rate == doctest::Approx(1e-3 * 0.81));
  double best_miou = -1.0;
  dvs::index_t best_epoch = 0;
  for (const auto& r : h) {
    CAPTURE(r.epoch);
    CHECK(std::isfinite(r.loss));
    REQUIRE(r.val_iou.size() == 9);
    // mIoU is the mean IoU of the classes present in the validation street (NaN marks the absent).
    double sum = 0.0;
    int present = 0;
    for (const double iou : r.val_iou)
      if (!std::isnan(iou)) {
        CHECK(iou >= 0.0);
        CHECK(iou <= 1.0);
        sum += iou, ++present;
      }
    REQUIRE(present >= 2);
    CHECK(present < 9);  // a 10 m street lacks some classes: they must not count as IoU 0
    CHECK(r.val_miou == doctest::Approx(sum / present));
    if (r.val_miou > best_miou) best_miou = r.val_miou, best_epoch = r.epoch;
  }
  // best.safetensors is the first epoch of the highest validation mIoU.
  CHECK(result.best_epoch == best_epoch);
  const std::string csv = slurp(run + "/metrics.csv");
  CHECK(csv.rfind("epoch,loss,train_accuracy,val_oa,val_miou,iou_ground,", 0) == 0);
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 4);
  // The recorded config reads back as the one given.
  CHECK(dvs::to_json(dvs::read_run_config(run)) == dvs::to_json(config));
  // A second fresh run into the same folder is refused.
  CHECK_THROWS_WITH_AS(dvs::train_network<TinyStreetNet>(config, run), doctest::Contains("already holds"), dvs::error);
}

TEST_CASE("a run stopped after epoch 1 and resumed ends exactly like the uninterrupted run") {
  const dvs::TrainConfig config = tiny_config();
  const std::string full = dvs_test::fresh_folder("run_uninterrupted");
  const dvs::TrainResult a = dvs::train_network<TinyStreetNet>(config, full);

  const std::string cut = dvs_test::fresh_folder("run_resumed");
  dvs::TrainHooks stop;
  stop.stop_after_epoch = [](dvs::index_t epoch) { return epoch == 1; };
  const dvs::TrainResult first = dvs::train_network<TinyStreetNet>(config, cut, stop);
  CHECK_FALSE(first.finished);
  CHECK(first.epochs_done == 1);
  const dvs::TrainResult b = dvs::resume_training<TinyStreetNet>(cut);
  CHECK(b.finished);
  REQUIRE(b.history.size() == a.history.size());
  for (std::size_t e = 0; e < a.history.size(); ++e) {
    CHECK(b.history[e].loss == a.history[e].loss);
    CHECK(b.history[e].train_accuracy == a.history[e].train_accuracy);
    CHECK(b.history[e].val_miou == a.history[e].val_miou);
  }
  CHECK(b.best_epoch == a.best_epoch);
  CHECK(slurp(cut + "/last.safetensors") == slurp(full + "/last.safetensors"));
  CHECK(slurp(cut + "/last.optimizer.safetensors") == slurp(full + "/last.optimizer.safetensors"));
  CHECK(slurp(cut + "/best.safetensors") == slurp(full + "/best.safetensors"));
  CHECK(b.prior_exponent == a.prior_exponent);
  CHECK(b.prior_adapt_exponent == a.prior_adapt_exponent);

  // Resuming a finished run does nothing (the recorded correction read back from state.json);
  // asking for more epochs extends it.
  const dvs::TrainResult again = dvs::resume_training<TinyStreetNet>(cut);
  CHECK(again.history.size() == 3);
  CHECK(again.prior_exponent == a.prior_exponent);
  CHECK(again.prior_adapt_exponent == a.prior_adapt_exponent);
  CHECK(dvs::resume_training<TinyStreetNet>(cut, {}, 4).epochs_done == 4);
}

TEST_CASE("a sampling exponent shares each epoch's centres by class size, says so, and is recorded") {
  dvs::TrainConfig config = tiny_config();
  config.epochs = 1;
  config.sampling_exponent = 0.5;
  const std::string run = dvs_test::fresh_folder("run_sampling");
  std::string messages;
  dvs::index_t samples = 0;
  dvs::TrainHooks hooks;
  hooks.on_message = [&](const std::string& m) { messages += m + "\n"; };
  hooks.on_batch = [&](const dvs::TrainProgress& p) { samples = p.samples; };
  REQUIRE(dvs::train_network<TinyStreetNet>(config, run, hooks).epochs_done == 1);
  CHECK(messages.find("centres per epoch (sampling exponent 0.5):") != std::string::npos);
  CHECK(dvs::read_run_config(run).sampling_exponent == 0.5);
  // A balanced run: the same epoch length, and no such line.
  const dvs::index_t shared_samples = samples;
  config.sampling_exponent = 0.0;
  messages.clear();
  samples = 0;
  dvs::train_network<TinyStreetNet>(config, dvs_test::fresh_folder("run_balanced"), hooks);
  CHECK(samples == shared_samples);
  CHECK(samples % config.points_per_class == 0);
  CHECK(messages.find("centres per epoch") == std::string::npos);
}

TEST_CASE("a resume may set a new learning-rate decay: it acts from the rate reached, and config.json records it") {
  dvs::TrainConfig config = tiny_config();
  config.lr_decay = 1.0;  // constant rate for the first epoch
  const std::string run = dvs_test::fresh_folder("run_new_decay");
  dvs::TrainHooks stop;
  stop.stop_after_epoch = [](dvs::index_t epoch) { return epoch == 1; };
  REQUIRE(dvs::train_network<TinyStreetNet>(config, run, stop).epochs_done == 1);

  CHECK_THROWS_WITH_AS(dvs::resume_training<TinyStreetNet>(run, {}, 3, 1.5), doctest::Contains("lr_decay"), dvs::error);
  CHECK(dvs::read_run_config(run).lr_decay == 1.0);  // a refused change leaves the run as it was
  CHECK(dvs::read_run_config(run).epochs == 3);

  const dvs::TrainResult r = dvs::resume_training<TinyStreetNet>(run, {}, 4, 0.5);
  REQUIRE(r.history.size() == 4);
  const double lr = config.learning_rate;
  CHECK(r.history[0].learning_rate == doctest::Approx(lr));
  CHECK(r.history[1].learning_rate == doctest::Approx(lr));  // decayed after each epoch from here on
  CHECK(r.history[2].learning_rate == doctest::Approx(lr * 0.5));
  CHECK(r.history[3].learning_rate == doctest::Approx(lr * 0.25));
  const dvs::TrainConfig recorded = dvs::read_run_config(run);
  CHECK(recorded.lr_decay == 0.5);
  CHECK(recorded.epochs == 4);
  CHECK(slurp(run + "/metrics.csv").find("\n4,") != std::string::npos);
}

TEST_CASE("resume detects a run folder torn between its checkpoint and its state") {
  dvs::TrainConfig config = tiny_config();
  config.val_files.clear();
  config.epochs = 2;
  const std::string run = dvs_test::fresh_folder("run_torn");
  dvs::TrainHooks stop;
  stop.stop_after_epoch = [](dvs::index_t) { return true; };
  dvs::train_network<TinyStreetNet>(config, run, stop);
  // Pretend epoch 2 had saved its optimizer but not its state: the saved step counts disagree.
  const std::string state_path = run + "/state.json";
  auto state = dvs::read_json_file(state_path);
  state["adam_steps"] = state["adam_steps"].get<long long>() + 1;
  std::ofstream(state_path) << state.dump();
  CHECK_THROWS_WITH_AS(dvs::resume_training<TinyStreetNet>(run), doctest::Contains("stopped while saving"), dvs::error);
}

TEST_CASE("TrainConfig: JSON round trip, partial files, unknown keys and bad values") {
  dvs::TrainConfig c;
  c.train_files = {"a.ply"};
  c.epochs = 7;
  c.augmentation.noise_sigma = 0.02;
  c.sampling_exponent = 0.3;
  c.augmentation.sparsify = true;
  c.augmentation.sparsify_min_keep = 0.2;
  c.augmentation.mix_probability = 0.3;
  c.augmentation.mix_clear_radius = 0.5;
  dvs::TrainConfig d;
  dvs::update_from_json(d, dvs::to_json(c), "test");
  CHECK(dvs::to_json(d) == dvs::to_json(c));
  CHECK(d.augmentation.sparsify);
  CHECK(d.augmentation.sparsify_min_keep == 0.2);
  CHECK(d.augmentation.mix_probability == 0.3);
  CHECK(d.augmentation.mix_clear_radius == 0.5);
  dvs::TrainConfig e;
  dvs::update_from_json(e, nlohmann::json{{"batch_size", 32}, {"augmentation", {{"rotate", false}}}}, "test");
  CHECK(e.batch_size == 32);
  CHECK_FALSE(e.augmentation.rotate);
  CHECK_FALSE(e.augmentation.sparsify);  // a run's config.json from before the key reads as before
  CHECK(e.augmentation.mix_probability == 0.0);
  CHECK(e.points_per_class == 1000);  // the paper's default is kept
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json{{"epoch", 3}}, "cfg.json"),
                       doctest::Contains("cfg.json: unknown setting 'epoch'"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json{{"augmentation", {{"flipp", true}}}}, "cfg.json"),
                       doctest::Contains("augmentation.flipp"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json{{"epochs", "many"}}, "cfg.json"),
                       doctest::Contains("cfg.json: setting 'epochs': expected a whole number"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json{{"learning_rate", "fast"}}, "cfg.json"),
                       doctest::Contains("'learning_rate' has the wrong type"), dvs::error);
  // Whole numbers only, and only those the field holds: JSON's reader would cast a float without
  // a check (1e42 into an int is undefined; the fuzzer found it) and wrap a large integer.
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json::parse(R"({"points_per_class": 1.6e42})"), "cfg.json"),
                       doctest::Contains("'points_per_class': expected a whole number"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json{{"epochs", 2.5}}, "cfg.json"),
                       doctest::Contains("got 2.5"), dvs::error);
  CHECK_THROWS_WITH_AS(dvs::update_from_json(e, nlohmann::json{{"threads", std::int64_t{1} << 40}}, "cfg.json"),
                       doctest::Contains("from -2147483648 to 2147483647, got 1099511627776"), dvs::error);
  CHECK_THROWS_AS(dvs::update_from_json(e, nlohmann::json{{"seed", -1}}, "cfg.json"), dvs::error);
  dvs::update_from_json(e, nlohmann::json{{"epochs", 12}, {"seed", std::uint64_t{1} << 63}}, "cfg.json");
  CHECK(e.epochs == 12);
  CHECK(e.seed == std::uint64_t{1} << 63);
  e.train_files = {"x.ply"};
  e.batch_size = 1;
  CHECK_THROWS_WITH_AS(e.check(), doctest::Contains("batch_size"), dvs::error);
  e.batch_size = 16;
  e.sampling_exponent = 1.5;
  CHECK_THROWS_WITH_AS(e.check(), doctest::Contains("sampling_exponent must lie in [0, 1]"), dvs::error);
  e.sampling_exponent = 0.0;
  e.prior_rule = "best";
  CHECK_THROWS_WITH_AS(e.check(), doctest::Contains("prior_rule must be regret or miou, got 'best'"), dvs::error);
  // Every error of the JSON reader is a dvs::error naming the file: bad syntax, and a number too
  // large for a double, which the JSON library reports as out_of_range (found by fuzzing).
  CHECK_THROWS_WITH_AS(dvs::parse_json_text("{\"epochs\": ", "cfg.json"), doctest::Contains("cfg.json: not valid JSON"),
                       dvs::error);
  CHECK_THROWS_WITH_AS(dvs::parse_json_text("{\"epochs\": 8e562}", "cfg.json"), doctest::Contains("cfg.json: not valid JSON"),
                       dvs::error);
}

TEST_CASE("TrainingSet lays files side by side and counts classes") {
  const dvs::ClassMap map = dvs::ClassMap::builtin("synthetic_street");
  const dvs::PointCloud street = dvs_test::tiny_street(4, 10.0);
  dvs::TrainingSet set;
  set.add(street, "a", map, 0.05);
  set.add(street, "b", map, 0.05);
  REQUIRE(set.file_points.size() == 2);
  CHECK(set.file_points[0] == set.file_points[1]);
  CHECK(set.file_points[0] < street.size());
  float max_first = -1e9f, min_second = 1e9f;
  for (dvs::index_t i = 0; i < set.size(); ++i) {
    const float x = set.positions[static_cast<std::size_t>(3 * i)];
    if (i < set.file_points[0]) max_first = std::max(max_first, x);
    else min_second = std::min(min_second, x);
  }
  CHECK(min_second - max_first >= 99.0f);
  dvs::index_t total = 0;
  for (auto n : set.class_counts) total += n;
  CHECK(total > 0);
  CHECK(total <= set.size());
  dvs::PointCloud unlabelled = street;
  unlabelled.labels.clear();
  CHECK_THROWS_WITH_AS(set.add(unlabelled, "u.ply", map, 0.05), doctest::Contains("u.ply: has no labels"), dvs::error);
}

TEST_CASE("a finished run records the training files' class frequencies and, by the older rule, the exponent best on them") {
  dvs::TrainConfig config = tiny_config();
  config.epochs = 1;
  config.prior_rule = "miou";
  const std::string run = dvs_test::fresh_folder("run_prior");
  std::string messages;
  dvs::index_t tuning_calls = 0;
  dvs::TrainHooks hooks;
  hooks.on_message = [&](const std::string& m) { messages += m + "\n"; };
  hooks.on_prior_tuning = [&](dvs::index_t, dvs::index_t) { ++tuning_calls; };
  const dvs::TrainResult result = dvs::train_network<TinyStreetNet>(config, run, hooks);
  REQUIRE(result.finished);
  CHECK(tuning_calls > 0);
  CHECK(messages.find("choosing the prior correction by the best mean IoU on the 1 training file(s), one centre per 1 m cell") !=
        std::string::npos);
  const dvs::PriorTuning& t = result.prior_tuning;
  REQUIRE(t.exponents == dvs::prior_exponent_candidates());
  CHECK(result.prior_exponent == t.chosen);
  for (std::size_t k = 0; k < t.exponents.size(); ++k) {
    CHECK(t.mean_iou[k] <= t.chosen_miou);
    if (t.exponents[k] < t.chosen) CHECK(t.mean_iou[k] < t.chosen_miou);  // ties go to the milder exponent
  }

  // The frequencies are those of every labelled point of the training file, before subsampling.
  const dvs::ClassMap map = dvs::resolve_class_map(config.class_map);
  const dvs::PointCloud train = dvs::read_cloud(config.train_files[0]);
  const std::vector<double> expected = dvs::class_frequencies(map.apply(train.labels), map.num_classes());
  for (const char* file : {"best.safetensors", "last.safetensors"}) {
    CAPTURE(file);
    const dvs::ModelInfo info = dvs::read_model_info(dvs::SafetensorsFile::read(run + "/" + file));
    CHECK(info.prior_exponent == result.prior_exponent);
    CHECK(info.prior_adapt_exponent < 0.0);
    REQUIRE(info.class_frequencies.size() == expected.size());
    for (std::size_t c = 0; c < expected.size(); ++c) CHECK(info.class_frequencies[c] == doctest::Approx(expected[c]));
  }
  CHECK(slurp(run + "/state.json").find("\"prior_exponent\"") != std::string::npos);

  // The same choice, made again from the saved network outside the training loop.
  dvs::Network<TinyStreetNet> best(map.num_classes(), 1);
  dvs::load_checkpoint(best, run + "/best.safetensors");
  dvs::ClassifyConfig cc = classify_config_like(config, config.prior_cell);
  cc.refine_cells.clear();
  const dvs::PriorTuning again =
      dvs::choose_prior_exponent(best, config.train_files, {}, map, expected, cc);
  CHECK(again.chosen == t.chosen);
  CHECK(again.mean_iou == t.mean_iou);

  // A fixed exponent is recorded as given, without classifying the training files.
  config.prior_exponent = 0.7;
  tuning_calls = 0;
  const std::string fixed = dvs_test::fresh_folder("run_prior_fixed");
  const dvs::TrainResult r = dvs::train_network<TinyStreetNet>(config, fixed, hooks);
  CHECK(r.prior_exponent == 0.7);
  CHECK(r.prior_tuning.exponents.empty());
  CHECK(tuning_calls == 0);
  CHECK(dvs::read_model_info(dvs::SafetensorsFile::read(fixed + "/best.safetensors")).prior_exponent == 0.7);
  CHECK(dvs::read_run_config(fixed).prior_exponent == 0.7);
}

TEST_CASE("by default a finished run records the correction of least regret over shifted mixes of its validation files") {
  dvs::TrainConfig config = tiny_config();
  config.epochs = 1;
  const std::string run = dvs_test::fresh_folder("run_prior_regret");
  std::string messages;
  dvs::index_t tuning_calls = 0;
  dvs::TrainHooks hooks;
  hooks.on_message = [&](const std::string& m) { messages += m + "\n"; };
  hooks.on_prior_tuning = [&](dvs::index_t, dvs::index_t) { ++tuning_calls; };
  REQUIRE(config.prior_rule == "regret");
  const dvs::TrainResult result = dvs::train_network<TinyStreetNet>(config, run, hooks);
  REQUIRE(result.finished);
  CHECK(tuning_calls > 0);
  CHECK(messages.find("choosing the prior correction by the least regret over shifted class mixes on the 1 validation "
                      "file(s), one centre per 1 m cell, refined at 0.5 m and 0.25 m") != std::string::npos);
  CHECK(messages.find("<- chosen") != std::string::npos);
  CHECK(result.prior_tuning.exponents.empty());
  const dvs::PriorChoice& choice = result.prior_choice;
  REQUIRE(choice.corrections.size() == 7);
  CHECK(result.prior_exponent == choice.exponent);
  CHECK(result.prior_adapt_exponent == choice.adapt_exponent);
  CHECK(choice.corrections[choice.comparison.chosen].adapt == (choice.adapt_exponent >= 0.0));
  for (const char* file : {"best.safetensors", "last.safetensors"}) {
    CAPTURE(file);
    const dvs::ModelInfo info = dvs::read_model_info(dvs::SafetensorsFile::read(run + "/" + file));
    CHECK(info.prior_exponent == result.prior_exponent);
    CHECK(info.prior_adapt_exponent == result.prior_adapt_exponent);
  }
  CHECK(dvs::read_run_config(run).prior_rule == "regret");

  // The same choice, made again from the saved network on the validation file.
  const dvs::ClassMap map = dvs::resolve_class_map(config.class_map);
  const dvs::PointCloud train = dvs::read_cloud(config.train_files[0]);
  const std::vector<double> f = dvs::class_frequencies(map.apply(train.labels), map.num_classes());
  dvs::Network<TinyStreetNet> best(map.num_classes(), 1);
  dvs::load_checkpoint(best, run + "/best.safetensors");
  dvs::ClassifyConfig cc = classify_config_like(config, config.prior_cell);  // refined at 0.5 and 0.25 m
  const dvs::PriorChoice again = dvs::choose_prior_by_regret(best, config.val_files, {}, map, f, cc);
  CHECK(again.comparison.regret == choice.comparison.regret);
  CHECK(again.comparison.chosen == choice.comparison.chosen);
  CHECK(again.exponent == choice.exponent);
  dvs::PointCloud unlabelled = dvs::read_cloud(config.val_files[0]);
  unlabelled.labels.clear();
  const std::string unlabelled_path = dvs_test::fresh_folder("prior_unlabelled") + "/u.ply";
  dvs::write_cloud(unlabelled_path, unlabelled);
  CHECK_THROWS_WITH_AS(dvs::choose_prior_by_regret(best, {unlabelled_path}, {}, map, f, cc),
                       doctest::Contains("u.ply: has no labels to choose the prior correction on"), dvs::error);

  // Without validation files it chooses on the training files.
  config.val_files.clear();
  messages.clear();
  const std::string run_train = dvs_test::fresh_folder("run_prior_regret_train");
  const dvs::TrainResult on_train = dvs::train_network<TinyStreetNet>(config, run_train, hooks);
  CHECK(messages.find("least regret over shifted class mixes on the 1 training file(s)") != std::string::npos);
  dvs::Network<TinyStreetNet> best_train(map.num_classes(), 1);
  dvs::load_checkpoint(best_train, run_train + "/best.safetensors");
  const dvs::PriorChoice on_train_again = dvs::choose_prior_by_regret(best_train, config.train_files, {}, map, f, cc);
  CHECK(on_train_again.comparison.regret == on_train.prior_choice.comparison.regret);
  CHECK(on_train.prior_exponent == on_train_again.exponent);
  CHECK(on_train.prior_adapt_exponent == on_train_again.adapt_exponent);
}

TEST_CASE("validation refines as dvs classify does unless val_refine is off; older run folders keep their rules") {
  dvs::TrainConfig config = tiny_config();
  config.epochs = 2;
  config.points_per_class = 40;  // enough for a network that labels more than one class
  config.prior_exponent = 0.5;  // no choice at the end: only the epochs' validation classifies
  const dvs::ClassMap map = dvs::resolve_class_map(config.class_map);
  dvs::PointCloud val = dvs::read_cloud(config.val_files[0]);
  val.choose_offset();
  const std::vector<std::int32_t> truth = map.apply(val.labels);
  // The epoch's validation mIoU is that of classify_cloud with dvs classify's refinement, or without.
  for (const bool refine : {false, true}) {
    CAPTURE(refine);
    config.val_refine = refine;
    const std::string run = dvs_test::fresh_folder(refine ? "run_val_refined" : "run_val_coarse");
    const dvs::TrainResult r = dvs::train_network<TinyStreetNet>(config, run);
    REQUIRE(r.finished);
    CHECK(dvs::read_run_config(run).val_refine == refine);
    dvs::Network<TinyStreetNet> net(map.num_classes(), 1);
    dvs::load_checkpoint(net, run + "/last.safetensors");
    dvs::ClassifyConfig cc = classify_config_like(config, config.val_cell);  // refined at 0.5 and 0.25 m
    const dvs::Classification refined = dvs::classify_cloud(net, val, cc);
    cc.refine_cells.clear();
    const dvs::Classification coarse = dvs::classify_cloud(net, val, cc);
    REQUIRE(refined.refined_centres > 0);
    dvs::ConfusionMatrix refined_cm(map.num_classes()), coarse_cm(map.num_classes());
    refined_cm.add(truth, refined.classes);
    coarse_cm.add(truth, coarse.classes);
    REQUIRE(refined_cm.mean_iou() != coarse_cm.mean_iou());  // else the check below tells nothing
    REQUIRE(r.history.size() == 2);
    CHECK(r.history[1].val_miou == doctest::Approx((refine ? refined_cm : coarse_cm).mean_iou()).epsilon(1e-12));
  }

  // A config.json without the newer keys (written before them) reads back with the older rules.
  const std::string old_run = dvs_test::fresh_folder("run_old_config");
  nlohmann::json j = dvs::to_json(config);
  j.erase("prior_rule");
  j.erase("val_refine");
  std::ofstream(old_run + "/config.json") << j.dump(2);
  const dvs::TrainConfig old = dvs::read_run_config(old_run);
  CHECK(old.prior_rule == "miou");
  CHECK_FALSE(old.val_refine);
  CHECK(dvs::read_run_config(old_run + "/../run_val_refined").prior_rule == "regret");
}
