// The `dvs` program end to end on tiny synthetic streets: every subcommand, the resume of an
// interrupted run, and the one-line errors (non-zero exit, no partial output) for bad input.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json.hpp>

#include "dvs/io/ply.hpp"
#include "dvs/io/safetensors.hpp"
#include "support/program_run.hpp"
#include "support/temp_dir.hpp"

namespace fs = std::filesystem;

namespace {

using Result = dvs::test::ProgramResult;
using dvs::test::slurp;

/// This run's scratch folder, of a unique name (two runs on one machine must not share it).
const std::string& folder() {
  static const dvs::test::TempDir scratch("cli");
  return scratch.path();
}

std::string at(const std::string& name) { return folder() + "/" + name; }

/// Runs `dvs ARGS` in the test folder, capturing stdout and stderr.
Result run_dvs(const std::string& args) { return dvs::test::run_in_folder(folder(), "'" DVS_CLI_PROGRAM "' " + args); }

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// The comma-separated cells of one CSV line.
std::vector<std::string> csv_cells(const std::string& line) {
  std::vector<std::string> cells;
  std::stringstream ss(line);
  for (std::string cell; std::getline(ss, cell, ',');) cells.push_back(cell);
  return cells;
}

/// A failure must end stderr with one line "dvs SUB: ..." that names `name` (progress lines may
/// come before it) and exit with status 1.
void check_one_line_failure(const Result& r, const std::string& name) {
  CHECK(r.status == 1);
  REQUIRE_MESSAGE(!r.err.empty(), "no message");
  CHECK_MESSAGE(r.err.back() == '\n', r.err);
  const std::string body = r.err.substr(0, r.err.size() - 1);
  const std::string last = body.substr(body.rfind('\n') == std::string::npos ? 0 : body.rfind('\n') + 1);
  CHECK_MESSAGE(last.rfind("dvs ", 0) == 0, r.err);
  CHECK_MESSAGE(contains(last, name), r.err);
  CHECK_MESSAGE(std::count(r.err.begin(), r.err.end(), ':') >= 1, r.err);
}

/// The streets and one tiny trained VoxNet, made once for all test cases.
void prepare() {
  static bool done = false;
  if (done) return;
  done = true;
  REQUIRE(run_dvs("synth --seed 1 --small --length 10 -o train.ply").status == 0);
  REQUIRE(run_dvs("synth --seed 2 --small --length 10 -o val.ply").status == 0);
  // The older prior rule records a fixed correction (the default may record adapted priors; a
  // test below covers them).
  const Result r = run_dvs("train --model voxnet --class-map synthetic_street --train train.ply --val val.ply --out run "
                       "--epochs 2 --points-per-class 4 --batch-size 8 --val-cell 2 --seed 3 --threads 1 --prior-rule miou");
  REQUIRE_MESSAGE(r.status == 0, r.err);
}

const char* const train_args =
    "train --model voxnet --train train.ply --epochs 2 --points-per-class 4 --batch-size 8 --seed 4 --threads 1";

}  // namespace

TEST_CASE("dvs --help and every subcommand's --help list their options") {
  const Result top = run_dvs("--help");
  CHECK(top.status == 0);
  for (const char* sub : {"train", "classify", "eval", "smooth", "reweight", "average", "prior-shift", "info", "synth", "plot", "forward"}) CHECK(contains(top.out, sub));
  CHECK(contains(run_dvs("train --help").out, "--points-per-class"));
  CHECK(contains(run_dvs("classify --help").out, "--png"));
  CHECK(contains(run_dvs("eval --help").out, "--truth"));
  CHECK(contains(run_dvs("smooth --help").out, "--radius"));
  CHECK(contains(run_dvs("reweight --help").out, "--prior-exponent"));
  CHECK(contains(run_dvs("prior-shift --help").out, "--shift-factors"));
  CHECK(run_dvs("").status != 0);  // a subcommand is required
}

TEST_CASE("dvs synth and dvs info describe a street") {
  prepare();
  const Result info = run_dvs("info train.ply");
  CHECK(info.status == 0);
  CHECK(contains(info.out, "format:     PLY"));
  CHECK(contains(info.out, "labels:     "));
  const Result bad = run_dvs("synth --seed 1 --length 3 -o short.ply");
  check_one_line_failure(bad, "length");
  CHECK_FALSE(fs::exists(at("short.ply")));
}

TEST_CASE("dvs info describes a CSV with projected coordinates; a truncated PLY fails in one line naming it") {
  std::ofstream(at("info_good.csv")) << "x,y,z,intensity,class\n512345.678,2,3,10,7\n512346.5,4,5,11,7\n512340,6,7,12,2\n";
  const Result good = run_dvs("info info_good.csv");
  CHECK_MESSAGE(good.status == 0, good.err);
  CHECK_MESSAGE(contains(good.out, "points:     3\n"), good.out);
  CHECK_MESSAGE(contains(good.out, "512340.000000 .. 512346.500000"), good.out);  // no float32 rounding of x
  CHECK_MESSAGE(contains(good.out, " 7 "), good.out);
  std::ofstream(at("info_bad.ply"), std::ios::binary)
      << "ply\nformat binary_little_endian 1.0\nelement vertex 1000000000000\nproperty float x\nproperty float y\n"
         "property float z\nend_header\nabc";
  const Result bad = run_dvs("info info_bad.ply");
  check_one_line_failure(bad, "info_bad.ply");
  CHECK_MESSAGE(std::count(bad.err.begin(), bad.err.end(), '\n') == 1, bad.err);
}

TEST_CASE("dvs train --keep-activations trains the same weights, and its config records it") {
  prepare();
  const Result lean = run_dvs(std::string(train_args) + " --out lean_run");
  REQUIRE_MESSAGE(lean.status == 0, lean.err);
  const Result kept = run_dvs(std::string(train_args) + " --out kept_run --keep-activations");
  REQUIRE_MESSAGE(kept.status == 0, kept.err);
  CHECK(contains(slurp(at("kept_run/config.json")), "\"keep_activations\": true"));
  CHECK(contains(slurp(at("lean_run/config.json")), "\"keep_activations\": false"));
  // Recomputing the per-voxel outputs changes no bit of the weights (VoxNet's first convolution
  // and LeakyReLU outputs are recomputed).
  CHECK(slurp(at("kept_run/last.safetensors")) == slurp(at("lean_run/last.safetensors")));
}

TEST_CASE("a bad DVS_THREADS is a one-line error before any work") {
  prepare();
  ::setenv("DVS_THREADS", "two", 1);
  const Result r = run_dvs(std::string(train_args) + " --out threads_run");
  ::unsetenv("DVS_THREADS");
  check_one_line_failure(r, "DVS_THREADS: must be a whole number of threads from 1 to 4096, got 'two'");
  CHECK_FALSE(fs::exists(at("threads_run")));
}

TEST_CASE("dvs train writes a run folder; dvs info reads its checkpoint; dvs plot draws its curve") {
  prepare();
  for (const char* f : {"config.json", "last.safetensors", "best.safetensors", "metrics.csv", "state.json"})
    CHECK_MESSAGE(fs::exists(at(std::string("run/") + f)), f);
  const std::string csv = slurp(at("run/metrics.csv"));
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 3);
  const Result info = run_dvs("info run/best.safetensors");
  CHECK(info.status == 0);
  CHECK(contains(info.out, "model:       VoxNet"));
  CHECK(contains(info.out, "classes:     9"));
  CHECK(contains(info.out, "pedestrian"));
  CHECK(contains(info.out, "parameters:  "));
  const Result plot = run_dvs("plot run/metrics.csv -o curve.png");
  CHECK(plot.status == 0);
  CHECK(slurp(at("curve.png")).substr(1, 3) == "PNG");
  // Several runs, as folders or metrics files: one curve each.
  fs::create_directories(at("run2"));
  fs::copy_file(at("run/metrics.csv"), at("run2/metrics.csv"), fs::copy_options::overwrite_existing);
  const Result runs = run_dvs("plot run run2/metrics.csv -o curves.png");
  CHECK_MESSAGE(runs.status == 0, runs.err);
  CHECK(contains(runs.out, "2 run(s) of val_miou"));
  CHECK(slurp(at("curves.png")).substr(1, 3) == "PNG");
  check_one_line_failure(run_dvs("plot run absent_run -o none.png"), "absent_run: no such run folder or metrics file");
  CHECK_FALSE(fs::exists(at("none.png")));
}

TEST_CASE("dvs train --sparsify and --mix are recorded, said, and change the training") {
  prepare();
  REQUIRE(run_dvs(std::string(train_args) + " --out plain_aug").status == 0);
  const auto plain = nlohmann::json::parse(slurp(at("plain_aug/config.json"))).at("augmentation");
  CHECK_FALSE(plain.at("sparsify").get<bool>());
  CHECK(plain.at("mix_probability").get<double>() == 0.0);
  struct Case {
    const char* option;
    const char* said;
    const char* key;
    double value;
  };
  for (const Case& c : {Case{"--sparsify 0.25", "augmentation: sparsify, with probability 0.5 a share of each neighbourhood's "
                                                "points drawn log-uniformly in [0.25, 1]", "sparsify_min_keep", 0.25},
                        Case{"--mix 0.5", "augmentation: mix, with probability 0.5 the surroundings of another training "
                                          "point added to a neighbourhood, beyond 0.25 m of its centre", "mix_probability", 0.5}}) {
    CAPTURE(c.option);
    fs::remove_all(at("extra_aug"));
    const Result r = run_dvs(std::string(train_args) + " " + c.option + " --out extra_aug");
    REQUIRE_MESSAGE(r.status == 0, r.err);
    CHECK(contains(r.err, c.said));
    CHECK(nlohmann::json::parse(slurp(at("extra_aug/config.json"))).at("augmentation").at(c.key).get<double>() == c.value);
    CHECK(slurp(at("extra_aug/last.safetensors")) != slurp(at("plain_aug/last.safetensors")));
  }
  CHECK(nlohmann::json::parse(slurp(at("extra_aug/config.json"))).at("augmentation").at("sparsify") == false);
}

TEST_CASE("dvs train --stop-after 1 then --resume gives the uninterrupted run's weights") {
  prepare();
  REQUIRE(run_dvs(std::string(train_args) + " --out whole").status == 0);
  REQUIRE(run_dvs(std::string(train_args) + " --out cut --stop-after 1").status == 0);
  CHECK(contains(slurp(at("cut/metrics.csv")), "\n1,"));
  CHECK_FALSE(contains(slurp(at("cut/metrics.csv")), "\n2,"));
  const Result resumed = run_dvs("train --resume cut");
  CHECK_MESSAGE(resumed.status == 0, resumed.err);
  CHECK(contains(resumed.out, "epoch 2/2"));
  CHECK(slurp(at("cut/last.safetensors")) == slurp(at("whole/last.safetensors")));
  CHECK(slurp(at("cut/last.optimizer.safetensors")) == slurp(at("whole/last.optimizer.safetensors")));
  // Losses and accuracies (columns before the timing ones) are the same too.
  const auto first_columns = [](const std::string& csv) {
    std::string out;
    std::stringstream s(csv);
    for (std::string line; std::getline(s, line);) out += line.substr(0, line.find(",,")) + "\n";
    return out;
  };
  CHECK(first_columns(slurp(at("cut/metrics.csv"))) == first_columns(slurp(at("whole/metrics.csv"))));
  // A resume may raise the epoch count; the epoch lines count to the new total.
  const Result extended = run_dvs("train --resume cut --epochs 3");
  CHECK_MESSAGE(extended.status == 0, extended.err);
  CHECK(contains(extended.out, "epoch 3/3"));
  CHECK_FALSE(contains(extended.out + extended.err, "epoch 3/2"));
  CHECK(contains(slurp(at("cut/metrics.csv")), "\n3,"));

  // A new decay for the later epochs is accepted and recorded; other settings are refused, named.
  const Result decayed = run_dvs("train --resume cut --epochs 4 --lr-decay 0.5");
  CHECK_MESSAGE(decayed.status == 0, decayed.err);
  CHECK(contains(slurp(at("cut/config.json")), "\"lr_decay\": 0.5"));
  CHECK(contains(slurp(at("cut/metrics.csv")), "\n4,"));
  check_one_line_failure(run_dvs("train --resume cut --epochs 5 --lr 0.01"), "give only --epochs and --lr-decay, not --lr");
  check_one_line_failure(run_dvs("train --resume cut --epochs 5 --seed 3"), "not --seed");
  check_one_line_failure(run_dvs("train --resume cut --epochs 5 --sampling-exponent 0.5"), "not --sampling-exponent");
  check_one_line_failure(run_dvs("train --resume cut --epochs 5 --sparsify 0.5"), "not --sparsify");
  check_one_line_failure(run_dvs("train --resume cut --epochs 5 --mix 0.5"), "not --mix");
  check_one_line_failure(run_dvs("train --resume cut --epochs 5 --lr-decay 2"), "--lr-decay: must lie in (0, 1]");
  CHECK_FALSE(contains(slurp(at("cut/metrics.csv")), "\n5,"));
}

TEST_CASE("dvs classify labels every point; dvs eval scores it") {
  prepare();
  const Result r =
      run_dvs("classify --model run/best.safetensors val.ply -o classified.ply --colour --png top.png --cell 1 --profile profile.json");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  // Where the time went: a summary on stderr, the figures as JSON.
  CHECK(contains(r.err, "time: reading "));
  CHECK(contains(r.err, " network "));
  CHECK(contains(r.err, "centres/s"));
  const nlohmann::json profile = nlohmann::json::parse(slurp(at("profile.json")));
  double steps = 0.0;
  for (const char* step : {"reading", "subsampling", "gathering", "voxelization", "network", "boundaries", "transfer", "writing", "other"}) {
    REQUIRE_MESSAGE(profile["seconds"].contains(step), step);
    CHECK(profile["seconds"][step].get<double>() >= 0.0);
    steps += profile["seconds"][step].get<double>();
  }
  CHECK(profile["seconds"]["network"].get<double>() > 0.0);
  CHECK(steps == doctest::Approx(profile["seconds"]["total"].get<double>()).epsilon(1e-6));
  CHECK(profile["network_share"].get<double>() > 0.0);
  CHECK(profile["network_share"].get<double>() <= 1.0);
  CHECK(profile["centres"].get<long long>() > 0);
  CHECK(profile["model"].get<std::string>() == "VoxNet");
  const Result info = run_dvs("info classified.ply");
  const Result truth = run_dvs("info val.ply");
  const auto points_line = [](const std::string& s) { return s.substr(s.find("points:"), s.find('\n', s.find("points:")) - s.find("points:")); };
  CHECK(points_line(info.out) == points_line(truth.out));
  for (const char* a : {"confidence", "red", "green", "blue", "label "}) CHECK_MESSAGE(contains(info.out, a), a);
  CHECK(slurp(at("top.png")).substr(1, 3) == "PNG");
  // Colours as uchar (what viewers read as 0-255), the class as an integer, confidence as float.
  const std::string ply = slurp(at("classified.ply"));
  const std::string header = ply.substr(0, ply.find("end_header"));
  for (const char* p : {"property uchar red\n", "property uchar green\n", "property uchar blue\n",
                        "property float confidence\n", "property uchar class\n"})
    CHECK_MESSAGE(contains(header, p), p);

  const Result e = run_dvs("eval --pred classified.ply --truth val.ply --class-map synthetic_street --csv m.csv --json m.json --png cm.png");
  REQUIRE_MESSAGE(e.status == 0, e.err);
  CHECK(contains(e.out, "ground"));
  CHECK(contains(e.out, "mIoU"));
  CHECK(contains(slurp(at("m.csv")), "mean_iou"));
  CHECK(contains(slurp(at("m.json")), "\"matrix\""));
  CHECK(slurp(at("cm.png")).substr(1, 3) == "PNG");

  // Smoothing keeps the points (and so stays comparable with the truth) and every field.
  const Result sm = run_dvs("smooth classified.ply -o smoothed.ply --k 5");
  REQUIRE_MESSAGE(sm.status == 0, sm.err);
  CHECK(contains(sm.out, "changed class (k 5)"));
  const Result smoothed_info = run_dvs("info smoothed.ply");
  CHECK(points_line(smoothed_info.out) == points_line(truth.out));
  for (const char* a : {"confidence", "red", "green", "blue", "label "}) CHECK_MESSAGE(contains(smoothed_info.out, a), a);
  CHECK(run_dvs("eval --pred smoothed.ply --truth val.ply --class-map synthetic_street").status == 0);
}

TEST_CASE("dvs classify --probabilities, then dvs reweight relabels from the probabilities") {
  prepare();
  // One pass at 1 m with the network's own argmax: reweighting its probabilities is then exact.
  const Result r = run_dvs("classify --model run/best.safetensors val.ply -o probs.ply --probabilities --cell 1 --no-refine --prior-exponent 0");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  const Result info = run_dvs("info probs.ply");
  for (const char* a : {"prob_ground", "prob_trash_can", "prob_vegetation", "confidence"}) CHECK_MESSAGE(contains(info.out, a), a);

  // All-one weights keep every class; the scores against the unweighted labels are perfect.
  const Result ones = run_dvs("reweight probs.ply -o ones.ply --class-map synthetic_street --class-weights 1 1 1 1 1 1 1 1 1");
  REQUIRE_MESSAGE(ones.status == 0, ones.err);
  CHECK(contains(ones.out, " 0 of "));
  const Result same = run_dvs("eval --pred ones.ply --truth probs.ply --truth-field class");
  REQUIRE_MESSAGE(same.status == 0, same.err);
  CHECK(contains(same.out, "OA 1.0000"));
  // The same weights given to classify give the same file's classes.
  REQUIRE(run_dvs("classify --model run/best.safetensors val.ply -o ones_direct.ply --cell 1 --no-refine --class-weights 1 1 1 1 1 1 1 1 1").status == 0);
  CHECK(contains(run_dvs("eval --pred ones_direct.ply --truth probs.ply --truth-field class").out, "OA 1.0000"));

  // Only class 2 (pole) weighted: every point becomes a pole, with confidence 1.
  const Result pole = run_dvs("reweight probs.ply -o pole.csv --class-map synthetic_street --class-weights 0 0 1 0 0 0 0 0 0");
  REQUIRE_MESSAGE(pole.status == 0, pole.err);
  std::stringstream lines(slurp(at("pole.csv")));
  std::string header;
  std::getline(lines, header);
  const std::vector<std::string> names = csv_cells(header);
  const auto column = std::find(names.begin(), names.end(), "class") - names.begin();
  const auto conf_column = std::find(names.begin(), names.end(), "confidence") - names.begin();
  REQUIRE(column < static_cast<long>(names.size()));
  REQUIRE(conf_column < static_cast<long>(names.size()));
  int rows = 0;
  for (std::string line; std::getline(lines, line); ++rows) {
    const std::vector<std::string> cells = csv_cells(line);
    REQUIRE(cells.size() == names.size());
    REQUIRE(cells[static_cast<std::size_t>(column)] == "2");
    REQUIRE(cells[static_cast<std::size_t>(conf_column)] == "1");
  }
  CHECK(rows > 100);

  // Weights from class frequencies: printed, so they can be given to classify.
  const Result prior = run_dvs("reweight probs.ply -o prior.ply --class-map synthetic_street --priors-from train.ply --prior-exponent 0.5");
  REQUIRE_MESSAGE(prior.status == 0, prior.err);
  CHECK(contains(prior.out, "class frequencies of 1 file(s): "));
  CHECK(contains(prior.out, "class weights (for dvs classify --class-weights): "));
  CHECK(contains(prior.out, "wrote prior.ply"));
  // The same correction in classify itself (--priors-from): the classes of the reweighted file.
  const Result direct = run_dvs("classify --model run/best.safetensors val.ply -o prior_direct.ply --cell 1 --no-refine --class-map "
                            "synthetic_street --priors-from train.ply --prior-exponent 0.5");
  REQUIRE_MESSAGE(direct.status == 0, direct.err);
  CHECK(contains(direct.out, "class frequencies of 1 file(s): "));
  CHECK(contains(run_dvs("eval --pred prior_direct.ply --truth prior.ply --truth-field class").out, "OA 1.0000"));
  CHECK_FALSE(contains(run_dvs("eval --pred prior_direct.ply --truth probs.ply --truth-field class").out, "OA 1.0000"));
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --class-map synthetic_street "
                             "--priors-from train.ply"),
                         "--priors-from: needs --prior-exponent");
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --priors-from train.ply --prior-exponent 1"),
                         "--priors-from: needs --class-map");
  // --prior-exponent alone uses the frequencies the checkpoint recorded: those of train.ply.
  REQUIRE(run_dvs("reweight probs.ply -o prior1.ply --class-map synthetic_street --priors-from train.ply --prior-exponent 1").status == 0);
  REQUIRE(run_dvs("classify --model run/best.safetensors val.ply -o prior1_direct.ply --cell 1 --no-refine --prior-exponent 1").status == 0);
  CHECK(contains(run_dvs("eval --pred prior1_direct.ply --truth prior1.ply --truth-field class").out, "OA 1.0000"));

  // Priors adapted to the file itself (EM on its probabilities): printed, and the same in classify,
  // whose one pass at 1 m gives every point its centre's row.
  const Result adapt = run_dvs("reweight probs.ply -o adapt.ply --class-map synthetic_street --adapt-priors");
  REQUIRE_MESSAGE(adapt.status == 0, adapt.err);
  CHECK(contains(adapt.out, "class priors of probs.ply (EM on its probabilities, "));
  const Result adapt_direct = run_dvs("classify --model run/best.safetensors val.ply -o adapt_direct.ply --cell 1 --no-refine --adapt-priors");
  REQUIRE_MESSAGE(adapt_direct.status == 0, adapt_direct.err);
  CHECK(contains(adapt_direct.err, "prior correction: the cloud's own class priors (EM after the coarse pass) ^ 1"));
  CHECK(contains(adapt_direct.err, "adapted class priors: ground "));
  CHECK(contains(run_dvs("eval --pred adapt_direct.ply --truth adapt.ply --truth-field class").out, "OA 1.0000"));
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --adapt-priors --class-weights 1 1 1 1 1 1 1 1 1"),
                         "--adapt-priors: give it or --class-weights, not both");
  check_one_line_failure(run_dvs("reweight probs.ply -o bad.ply --class-map synthetic_street --adapt-priors --priors-from train.ply "
                             "--prior-exponent 1"),
                         "give one of");

  check_one_line_failure(run_dvs("reweight val.ply -o bad.ply --class-map synthetic_street --class-weights 1 1 1 1 1 1 1 1 1"),
                         "prob_ground");
  check_one_line_failure(run_dvs("reweight probs.ply -o bad.ply --class-map synthetic_street --class-weights 1 1"), "2 weight(s) for 9");
  check_one_line_failure(run_dvs("reweight probs.ply -o bad.ply --class-map synthetic_street --class-weights 1 1 1 1 1 1 1 1 1 "
                             "--priors-from train.ply --prior-exponent 1"),
                         "give one of");
  check_one_line_failure(run_dvs("reweight probs.ply -o bad.ply --class-map synthetic_street --priors-from train.ply"),
                         "--prior-exponent");
  CHECK_FALSE(fs::exists(at("bad.ply")));
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --class-weights 1 2"), "2 weight(s) for 9");
  CHECK_FALSE(fs::exists(at("bad.ply")));
}

TEST_CASE("dvs average gives every point the mean of several classifications' probabilities; dvs reweight corrects it") {
  prepare();
  // Two classifications of val.ply that differ: 1 m and 2 m cells.
  for (const char* cell : {"1", "2"}) {
    const Result r = run_dvs(std::string("classify --model run/best.safetensors val.ply -o avg_") + cell + ".ply --probabilities --cell " +
                             cell + " --no-refine --prior-exponent 0");
    REQUIRE_MESSAGE(r.status == 0, r.err);
  }
  const Result both = run_dvs("average avg_1.ply avg_2.ply -o avg_mean.ply --class-map synthetic_street");
  REQUIRE_MESSAGE(both.status == 0, both.err);
  CHECK(contains(both.out, "the mean probabilities of 2 classifications"));
  const dvs::PointCloud one = dvs::read_ply(at("avg_1.ply")), two = dvs::read_ply(at("avg_2.ply"));
  const dvs::PointCloud mean = dvs::read_ply(at("avg_mean.ply"));
  REQUIRE(mean.size() == one.size());
  CHECK(mean.x == one.x);
  for (const auto& name : {"prob_ground", "prob_vegetation", "prob_trash_can"}) {
    REQUIRE_MESSAGE(one.find_attribute(name) != nullptr, name);
    REQUIRE_MESSAGE(mean.find_attribute(name) != nullptr, name);
  }
  const auto* const confidence = mean.find_attribute("confidence");
  REQUIRE(confidence != nullptr);
  int differing = 0;
  for (std::size_t i = 0; i < one.x.size(); ++i) {
    // Each point's class is the argmax of the mean, its confidence that mean.
    float top = -1.0f;
    std::int32_t best = -1;
    std::size_t k = 0;
    for (const auto& attribute : mean.attributes) {
      if (attribute.name.rfind("prob_", 0) != 0) continue;
      const float a = one.find_attribute(attribute.name)->values[i], b = two.find_attribute(attribute.name)->values[i];
      REQUIRE(attribute.values[i] == doctest::Approx((a + b) / 2.0f).epsilon(1e-6));
      if (attribute.values[i] > top) {
        top = attribute.values[i];
        best = static_cast<std::int32_t>(k);
      }
      ++k;
    }
    REQUIRE(k == 9);
    REQUIRE(mean.labels[i] == best);
    REQUIRE(confidence->values[i] == doctest::Approx(top).epsilon(1e-6));
    differing += one.labels[i] != two.labels[i] ? 1 : 0;
  }
  CHECK(differing > 0);  // else the test would not tell a mean from a copy
  // The members' order does not matter; a member averaged with itself is itself.
  REQUIRE(run_dvs("average avg_2.ply avg_1.ply -o avg_mean21.ply --class-map synthetic_street").status == 0);
  CHECK(dvs::read_ply(at("avg_mean21.ply")).labels == mean.labels);
  REQUIRE(run_dvs("average avg_1.ply avg_1.ply -o avg_self.ply --class-map synthetic_street").status == 0);
  const dvs::PointCloud self = dvs::read_ply(at("avg_self.ply"));
  CHECK(self.labels == one.labels);
  CHECK(self.find_attribute("prob_pole")->values == one.find_attribute("prob_pole")->values);
  // The mean is a classified file with probabilities: dvs reweight corrects it.
  const Result corrected = run_dvs("reweight avg_mean.ply -o avg_mean_prior.ply --class-map synthetic_street --priors-from train.ply "
                                   "--prior-exponent 1");
  REQUIRE_MESSAGE(corrected.status == 0, corrected.err);
  CHECK(contains(corrected.out, "wrote avg_mean_prior.ply"));

  // Bad input: one line naming the problem, no output.
  check_one_line_failure(run_dvs("average avg_1.ply -o avg_bad.ply --class-map synthetic_street"), "at least two");
  check_one_line_failure(run_dvs("average avg_1.ply val.ply -o avg_bad.ply --class-map synthetic_street"), "prob_ground");
  REQUIRE(run_dvs("classify --model run/best.safetensors train.ply -o avg_train.ply --probabilities --cell 1 --no-refine").status == 0);
  check_one_line_failure(run_dvs("average avg_1.ply avg_train.ply -o avg_bad.ply --class-map synthetic_street"),
                         "give classifications of one cloud");
  CHECK_FALSE(fs::exists(at("avg_bad.ply")));
}

TEST_CASE("dvs prior-shift scores each correction in each shifted scene; its own-mix column is dvs reweight then dvs eval") {
  prepare();
  const Result r0 = run_dvs("classify --model run/best.safetensors val.ply -o shift_probs.ply --probabilities --cell 1 --no-refine");
  REQUIRE_MESSAGE(r0.status == 0, r0.err);
  const Result r = run_dvs("prior-shift shift_probs.ply --truth val.ply --class-map synthetic_street --priors-from train.ply "
                           "--exponents 0,1 --shift-factors 8 --csv shift.csv");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  CHECK(contains(r.out, "chosen (least regret, then best mean): "));
  CHECK(contains(r.out, "<- chosen"));

  std::stringstream lines(slurp(at("shift.csv")));
  std::string line;
  std::getline(lines, line);
  const std::vector<std::string> header = csv_cells(line);
  REQUIRE(header.size() >= 8);
  CHECK(header[3] == "own mix");
  CHECK(header[header.size() - 4] == "worst");
  CHECK(header[header.size() - 2] == "regret");
  std::vector<std::vector<std::string>> rows;
  while (std::getline(lines, line)) rows.push_back(csv_cells(line));
  REQUIRE(rows.size() == 4);  // f^0, f^1, then the adapted priors ^0.5 and ^1
  CHECK(rows[0][1] == "training");
  CHECK(rows[2][1] == "adapted");
  int chosen = 0;
  double least_regret = 2.0;
  for (const auto& row : rows) {
    REQUIRE(row.size() == header.size());
    const double worst = std::stod(row[row.size() - 4]), regret = std::stod(row[row.size() - 2]);
    least_regret = std::min(least_regret, regret);
    CHECK(regret >= 0.0);
    for (std::size_t k = 3; k + 4 < row.size(); ++k) CHECK(std::stod(row[k]) >= worst - 1e-6);
    chosen += row.back() == "1" ? 1 : 0;
  }
  CHECK(chosen == 1);
  for (const auto& row : rows)
    if (row.back() == "1") CHECK(std::stod(row[row.size() - 2]) == least_regret);
  // A row's regret is at least its gap to every column's best.
  for (std::size_t k = 3; k + 4 < header.size(); ++k) {
    double best = 0.0;
    for (const auto& row : rows) best = std::max(best, std::stod(row[k]));
    for (const auto& row : rows) CHECK(std::stod(row[row.size() - 2]) >= best - std::stod(row[k]) - 1e-6);
  }

  // The fixed corrections' own-mix scores are those of the relabelled file itself.
  for (const char* a : {"0", "1"}) {
    REQUIRE(run_dvs(std::string("reweight shift_probs.ply -o shift_f.ply --class-map synthetic_street --priors-from train.ply "
                                "--prior-exponent ") + a).status == 0);
    const Result e = run_dvs("eval --pred shift_f.ply --truth val.ply --class-map synthetic_street");
    REQUIRE_MESSAGE(e.status == 0, e.err);
    const std::size_t at_miou = e.out.rfind("mIoU ");
    REQUIRE(at_miou != std::string::npos);
    const double miou = std::stod(e.out.substr(at_miou + 5));
    const auto& row = rows[std::string(a) == "0" ? 0 : 1];
    CAPTURE(a);
    CHECK(std::stod(row[3]) == doctest::Approx(miou).epsilon(1e-4));
  }

  check_one_line_failure(run_dvs("prior-shift shift_probs.ply --truth val.ply --class-map synthetic_street --no-adapt"),
                         "no correction to compare");
  check_one_line_failure(run_dvs("prior-shift shift_probs.ply --truth val.ply --class-map synthetic_street --shift-factors 1"),
                         "a shift factor must be finite and > 1");
  check_one_line_failure(run_dvs("prior-shift shift_probs.ply --truth train.ply --class-map synthetic_street"), "points");
  check_one_line_failure(run_dvs("prior-shift val.ply --truth val.ply --class-map synthetic_street"), "prob_ground");
}

TEST_CASE("dvs classify --views averages symmetric views of each grid; other counts are refused") {
  prepare();
  // Two views: the averaging path at a quarter of eight views' cost (test_classify_cloud checks
  // the four-view average against grids turned by hand).
  const Result r = run_dvs("classify --model run/best.safetensors val.ply -o views.ply --views 2 --cell 1 --probabilities --colour");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  const Result info = run_dvs("info views.ply");
  for (const char* a : {"prob_ground", "confidence", "red", "green", "blue"}) CHECK_MESSAGE(contains(info.out, a), a);
  CHECK(run_dvs("eval --pred views.ply --truth val.ply --class-map synthetic_street").status == 0);
  for (const char* bad : {"3", "0", "16"}) {
    check_one_line_failure(run_dvs(std::string("classify --model run/best.safetensors val.ply -o bad.ply --views ") + bad),
                           "--views: expected 1, 2, 4 or 8, got " + std::string(bad));
    CHECK_FALSE(fs::exists(at("bad.ply")));
  }
}

TEST_CASE("dvs classify --refine classifies again near class boundaries; cells not finer are refused") {
  prepare();
  const Result r = run_dvs("classify --model run/best.safetensors val.ply -o refined.ply --cell 1 --refine 0.5,0.25 --probabilities");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  CHECK(contains(r.err, "point labels made again near class boundaries"));
  CHECK(run_dvs("eval --pred refined.ply --truth val.ply --class-map synthetic_street").status == 0);
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --cell 1 --refine 1"),
                         "--refine: each cell must be positive and finer than the one before it, got 1 m after 1 m");
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --cell 1 --refine 0.5,0.5"),
                         "got 0.5 m after 0.5 m");
  CHECK_FALSE(fs::exists(at("bad.ply")));
}

TEST_CASE("dvs classify by default: 1 m cells refined at 0.5 and 0.25 m, the prior correction chosen in training") {
  prepare();
  // Training chose the exponent on its training file and recorded it with the class frequencies.
  const Result info = run_dvs("info run/best.safetensors");
  REQUIRE_MESSAGE(info.status == 0, info.err);
  CHECK(contains(info.out, "% of the training points)"));
  const std::string marker = "prior:       class frequencies ^ ";
  REQUIRE_MESSAGE(contains(info.out, marker), info.out);
  const std::size_t at_a = info.out.find(marker) + marker.size();
  const std::string a = info.out.substr(at_a, info.out.find(' ', at_a) - at_a);

  const Result d = run_dvs("classify --model run/best.safetensors val.ply -o default.csv");
  REQUIRE_MESSAGE(d.status == 0, d.err);
  CHECK(contains(d.err, "point labels made again near class boundaries"));
  if (a != "0") CHECK_MESSAGE(contains(d.err, "prior correction: class frequencies of the training files ^ " + a), d.err);
  // The same as the protocol spelled out.
  const Result e = run_dvs("classify --model run/best.safetensors val.ply -o explicit.csv --cell 1 --refine 0.5,0.25 --prior-exponent " + a);
  REQUIRE_MESSAGE(e.status == 0, e.err);
  CHECK(slurp(at("default.csv")) == slurp(at("explicit.csv")));
  // Switched off: one pass at 1 m, the network's own argmax.
  const Result off = run_dvs("classify --model run/best.safetensors val.ply -o off.csv --no-refine --prior-exponent 0");
  REQUIRE_MESSAGE(off.status == 0, off.err);
  CHECK(contains(off.err, "prior correction: off (--prior-exponent 0)"));
  CHECK_FALSE(contains(off.err, "made again near class boundaries"));
  // --cell alone keeps the default refinement cells finer than it.
  const Result coarse = run_dvs("classify --model run/best.safetensors val.ply -o coarse.csv --cell 2");
  REQUIRE_MESSAGE(coarse.status == 0, coarse.err);
  CHECK(contains(coarse.err, "point labels made again near class boundaries"));

  // dvs train says how it chose; a fixed exponent is recorded as given; a bad one is refused.
  const Result t = run_dvs(std::string(train_args) + " --class-map synthetic_street --out run_prior_fixed --prior-exponent 0.5");
  REQUIRE_MESSAGE(t.status == 0, t.err);
  CHECK_FALSE(contains(t.err, "choosing the prior exponent"));
  CHECK(contains(run_dvs("info run_prior_fixed/last.safetensors").out, "prior:       class frequencies ^ 0.5 "));
  check_one_line_failure(run_dvs(std::string(train_args) + " --out run_bad_prior --prior-exponent x"),
                         "--prior-exponent: expected tune or a number >= 0, got 'x'");
  CHECK_FALSE(fs::exists(at("run_bad_prior")));
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o bad.ply --class-weights 1 1 1 1 1 1 1 1 1 "
                             "--prior-exponent 1"),
                         "--prior-exponent: give it or --class-weights, not both");
}

TEST_CASE("dvs train chooses the prior correction when it ends: least regret by default, the best mIoU by the older rule") {
  prepare();
  const Result t = run_dvs(std::string(train_args) + " --class-map synthetic_street --out run_prior_tuned");
  REQUIRE_MESSAGE(t.status == 0, t.err);
  CHECK(contains(t.err, "choosing the prior correction by the least regret over shifted class mixes on the 1 training file(s), "
                        "one centre per 1 m cell"));
  CHECK(contains(t.err, "prior correction (regret, worst and mean mIoU over "));
  CHECK(contains(t.err, "adapted priors ^ 0.5"));
  CHECK(contains(t.err, "<- chosen"));
  CHECK(contains(t.out, "prior correction recorded for dvs classify: "));
  CHECK(contains(slurp(at("run_prior_tuned/state.json")), "\"prior_exponent\""));
  CHECK(contains(slurp(at("run_prior_tuned/config.json")), "\"prior_rule\": \"regret\""));
  CHECK(contains(run_dvs("info run_prior_tuned/best.safetensors").out, "(dvs classify's default correction"));

  const Result old = run_dvs(std::string(train_args) + " --class-map synthetic_street --prior-rule miou --out run_prior_miou");
  REQUIRE_MESSAGE(old.status == 0, old.err);
  CHECK(contains(old.err, "choosing the prior correction by the best mean IoU on the 1 training file(s), one centre per 1 m cell"));
  CHECK(contains(old.err, "prior exponent (mean IoU on the files): 0:"));
  CHECK(contains(old.err, "; chosen "));
  CHECK(contains(old.out, "prior correction recorded for dvs classify: class frequencies of the training files ^ "));
  CHECK(run_dvs(std::string(train_args) + " --prior-rule best --out run_prior_bad").status != 0);
  CHECK_FALSE(fs::exists(at("run_prior_bad")));
}

namespace {

/// A copy of checkpoint `from` whose metadata also says key = value.
void copy_checkpoint_with(const std::string& from, const std::string& to, const std::string& key, const std::string& value) {
  const dvs::SafetensorsFile file = dvs::SafetensorsFile::read(at(from));
  dvs::SafetensorsWriter writer;
  for (const auto& [k, v] : file.metadata()) writer.set_metadata(k, v);
  writer.set_metadata(key, value);
  for (const auto& [name, e] : file.entries()) {
    const auto bytes = file.bytes(name);
    writer.add(name, e.dtype, e.shape, bytes.data(), bytes.size());
  }
  writer.write(at(to));
}

}  // namespace

TEST_CASE("a checkpoint that records adapted priors: dvs classify adapts by default, in memory and out of core") {
  prepare();
  copy_checkpoint_with("run/best.safetensors", "adapting.safetensors", "prior_adapt_exponent", "1");
  const Result info = run_dvs("info adapting.safetensors");
  CHECK(contains(info.out, "prior:       the cloud's own class priors (EM) ^ 1 (dvs classify's default correction; the fixed one of "
                           "least regret: class frequencies ^ "));
  const Result r = run_dvs("classify --model adapting.safetensors val.ply -o adapting.ply --cell 1 --no-refine");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  CHECK(contains(r.err, "prior correction: the cloud's own class priors (EM after the coarse pass) ^ 1 (chosen when the model "
                        "was trained"));
  CHECK(contains(r.err, "adapted class priors: "));
  // The same labels as asking for the adaptation by hand with the checkpoint it came from.
  REQUIRE(run_dvs("classify --model run/best.safetensors val.ply -o adapting_by_hand.ply --cell 1 --no-refine --adapt-priors").status == 0);
  CHECK(dvs::read_ply(at("adapting.ply")).labels == dvs::read_ply(at("adapting_by_hand.ply")).labels);
  // An explicit exponent replaces the recorded adaptation.
  const Result fixed = run_dvs("classify --model adapting.safetensors val.ply -o adapting_fixed.ply --cell 1 --no-refine --prior-exponent 0");
  REQUIRE_MESSAGE(fixed.status == 0, fixed.err);
  CHECK(contains(fixed.err, "prior correction: off (--prior-exponent 0)"));
  CHECK_FALSE(contains(fixed.err, "adapted class priors"));
  // Out of core: the same adaptation, the in-memory labels.
  const Result ooc = run_dvs("classify --model adapting.safetensors val.ply -o adapting_ooc.ply --cell 1 --no-refine --out-of-core");
  REQUIRE_MESSAGE(ooc.status == 0, ooc.err);
  CHECK(contains(ooc.err, "prior correction: the cloud's own class priors (EM after the coarse pass) ^ 1"));
  CHECK(contains(ooc.err, "adapted class priors: "));
  CHECK(dvs::read_ply(at("adapting_ooc.ply")).labels == dvs::read_ply(at("adapting.ply")).labels);
}

namespace {

/// Writes `rows` (one "x,y,z,value" text per line) under a header "x,y,z,FIELD".
void write_rows(const std::string& name, const std::string& field, const std::vector<std::string>& rows) {
  std::ofstream out(at(name));
  out << "x,y,z," << field << "\n";
  for (const auto& r : rows) out << r << "\n";
}

/// A labelled file pair of n points with truth classes 0..classes-1 (some -1: ignored) and
/// predictions right about two times in three; seeded, so the files differ from each other.
std::pair<std::vector<std::string>, std::vector<std::string>> eval_rows(int n, int classes, unsigned seed) {
  std::vector<std::string> pred, truth;
  unsigned s = seed;
  const auto next = [&] { return s = s * 1103515245u + 12345u, (s >> 16) & 0x7fff; };
  for (int i = 0; i < n; ++i) {
    const std::string xyz = std::to_string(i) + "," + std::to_string(seed) + ",0,";
    const int t = next() % 11 == 0 ? -1 : static_cast<int>(next() % static_cast<unsigned>(classes));
    const int p = next() % 3 != 0 && t >= 0 ? t : static_cast<int>(next() % static_cast<unsigned>(classes));
    truth.push_back(xyz + std::to_string(t));
    pred.push_back(xyz + std::to_string(p));
  }
  return {pred, truth};
}

}  // namespace

TEST_CASE("dvs eval of several pairs scores their summed matrix, as one concatenated pair") {
  // The second file has a class the first lacks: the class count must come from all files.
  const auto [a_pred, a_truth] = eval_rows(300, 3, 5);
  const auto [b_pred, b_truth] = eval_rows(200, 4, 6);
  write_rows("a_pred.csv", "class", a_pred);
  write_rows("a_truth.csv", "label", a_truth);
  write_rows("b_pred.csv", "class", b_pred);
  write_rows("b_truth.csv", "label", b_truth);
  std::vector<std::string> ab_pred = a_pred, ab_truth = a_truth;
  ab_pred.insert(ab_pred.end(), b_pred.begin(), b_pred.end());
  ab_truth.insert(ab_truth.end(), b_truth.begin(), b_truth.end());
  write_rows("ab_pred.csv", "class", ab_pred);
  write_rows("ab_truth.csv", "label", ab_truth);

  const Result two = run_dvs("eval --pred a_pred.csv b_pred.csv --truth a_truth.csv b_truth.csv --csv two.csv --json two.json");
  REQUIRE_MESSAGE(two.status == 0, two.err);
  const Result one = run_dvs("eval --pred ab_pred.csv --truth ab_truth.csv --csv one.csv --json one.json");
  REQUIRE_MESSAGE(one.status == 0, one.err);
  CHECK(slurp(at("two.csv")) == slurp(at("one.csv")));
  // The combined table closes the several-pair output; a single pair prints the table alone.
  CHECK(two.out.size() > one.out.size());
  CHECK(two.out.substr(two.out.size() - one.out.size()) == one.out);
  CHECK(one.out.rfind("class ", 0) == 0);
  CHECK(contains(two.out, "a_pred.csv vs a_truth.csv: 300 points, "));
  CHECK(contains(two.out, "b_pred.csv vs b_truth.csv: 200 points, "));
  CHECK(contains(two.out, "all 2 files:"));
  // The JSON is the single pair's plus the per-file summaries.
  const std::string two_json = slurp(at("two.json")), one_json = slurp(at("one.json"));
  CHECK(contains(two_json, "\"files\""));
  CHECK_FALSE(contains(one_json, "\"files\""));
  CHECK(contains(two_json, one_json.substr(0, one_json.find("\"matrix\""))));

  check_one_line_failure(run_dvs("eval --pred a_pred.csv b_pred.csv --truth a_truth.csv --csv bad.csv"), "--truth");
  CHECK_FALSE(fs::exists(at("bad.csv")));
  // A bad pair anywhere fails the whole evaluation and names the file.
  check_one_line_failure(run_dvs("eval --pred a_pred.csv b_pred.csv --truth a_truth.csv ab_truth.csv --csv bad.csv"), "b_pred.csv");
  CHECK_FALSE(fs::exists(at("bad.csv")));
}

TEST_CASE("dvs smooth fixes an isolated label and keeps every other field") {
  // A 7 x 7 grid of class 1 with one point of class 3 in the middle (confidence 0.25 there).
  std::vector<std::string> rows;
  for (int y = 0; y < 7; ++y)
    for (int x = 0; x < 7; ++x) {
      const bool odd = x == 3 && y == 3;
      rows.push_back(std::to_string(x) + "," + std::to_string(y) + ",0," + std::to_string(x * 10 + y) + "," +
                     (odd ? "0.25" : "0.75") + "," + (odd ? "3" : "1"));
    }
  write_rows("grid.csv", "intensity,confidence,class", rows);
  const Result r = run_dvs("smooth grid.csv -o grid_smoothed.csv");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  CHECK(contains(r.out, "1 of 49 points changed class (k 10)"));
  const std::string text = slurp(at("grid_smoothed.csv"));
  std::stringstream lines(text);
  std::string header;
  std::getline(lines, header);
  CHECK(header == "x,y,z,intensity,confidence,class");
  int rows_read = 0;
  for (std::string line; std::getline(lines, line); ++rows_read) {
    CAPTURE(line);
    CHECK(line.substr(line.rfind(',') + 1) == "1");
    CHECK(contains(line, ",0.75,"));  // the relabelled point took its neighbour's confidence
  }
  CHECK(rows_read == 49);
  CHECK(contains(text, "\n3,3,0,33,0.75,1\n"));  // its own intensity

  // k = 1 changes nothing; a radius below the grid spacing leaves every point alone.
  REQUIRE(run_dvs("smooth grid.csv -o grid_k1.csv --k 1").status == 0);
  CHECK(contains(slurp(at("grid_k1.csv")), "\n3,3,0,33,0.25,3\n"));
  REQUIRE(run_dvs("smooth grid.csv -o grid_r.csv --radius 0.5").status == 0);
  CHECK(contains(slurp(at("grid_r.csv")), "\n3,3,0,33,0.25,3\n"));

  check_one_line_failure(run_dvs("smooth grid.csv -o grid_bad.csv --k 0"), "--k");
  CHECK_FALSE(fs::exists(at("grid_bad.csv")));
  check_one_line_failure(run_dvs("smooth grid.csv -o grid_bad.csv --pred-field prediction"), "grid.csv");
  CHECK_FALSE(fs::exists(at("grid_bad.csv")));
}

TEST_CASE("labels the class map does not know are reported by dvs eval and dvs train, never dropped silently") {
  // 40 points of ground (id 1) and building (2), 10 of id 0 (listed as ignored), 7 of id 77 and
  // 3 of id 12, which synthetic_street does not list; 0.3 m apart, so subsampling keeps them all.
  std::vector<std::string> truth, pred;
  const auto add = [&](int id, int n) {
    for (int k = 0; k < n; ++k) {
      const int i = static_cast<int>(truth.size());
      const std::string xyz = std::to_string(0.3 * (i % 8)) + "," + std::to_string(0.3 * (i / 8)) + ",0,";
      truth.push_back(xyz + std::to_string(id));
      pred.push_back(xyz + "0");
    }
  };
  add(1, 20);
  add(0, 10);
  add(77, 7);
  add(2, 20);
  add(12, 3);
  write_rows("odd_truth.csv", "label", truth);
  write_rows("odd_pred.csv", "class", pred);
  const std::string ignored = "odd_truth.csv: 10 points with ignored labels (id 0: 10)\n";
  const std::string unknown = "odd_truth.csv: 7 points with label 77, not in the class map 'synthetic_street', ignored\n"
                              "odd_truth.csv: 3 points with label 12, not in the class map 'synthetic_street', ignored\n";
  const Result e = run_dvs("eval --pred odd_pred.csv --truth odd_truth.csv --class-map synthetic_street");
  REQUIRE_MESSAGE(e.status == 0, e.err);
  CHECK(e.err == ignored + unknown);  // stderr; stdout keeps the table alone
  CHECK_FALSE(contains(e.out, "not in the class map"));

  const Result t = run_dvs("train --model voxnet --class-map synthetic_street --train odd_truth.csv --val odd_truth.csv "
                       "--out odd_run --epochs 1 --points-per-class 4 --batch-size 8 --seed 4 --threads 1");
  REQUIRE_MESSAGE(t.status == 0, t.err);
  // Once for the training file, once for the same file as validation.
  const std::string both = ignored + unknown;
  const auto first = t.err.find(both);
  REQUIRE_MESSAGE(first != std::string::npos, t.err);
  CHECK_MESSAGE(t.err.find(both, first + both.size()) != std::string::npos, t.err);

  // A --class-map that names nothing: the built-in names, or that the file does not exist.
  check_one_line_failure(run_dvs("eval --pred odd_pred.csv --truth odd_truth.csv --class-map oakland"),
                         "'oakland' is neither a built-in class map (oakland3d-5, semantickitti,");
  check_one_line_failure(run_dvs("eval --pred odd_pred.csv --truth odd_truth.csv --class-map maps/oakland.csv"),
                         "class map file 'maps/oakland.csv' does not exist (built-in maps: oakland3d-5,");
}

TEST_CASE("bad arguments and bad files: one line naming the problem, exit 1, no output left") {
  prepare();
  check_one_line_failure(run_dvs("classify --model missing.safetensors val.ply -o out1.ply"), "missing.safetensors");
  CHECK_FALSE(fs::exists(at("out1.ply")));

  std::ofstream(at("broken.safetensors")) << "not a checkpoint";
  check_one_line_failure(run_dvs("classify --model broken.safetensors val.ply -o out2.ply"), "broken.safetensors");
  CHECK_FALSE(fs::exists(at("out2.ply")));

  std::ofstream(at("bad.ply")) << "ply\nformat binary_little_endian 1.0\nelement vertex 99\nproperty float x\nend_header\nxx";
  check_one_line_failure(run_dvs("classify --model run/best.safetensors bad.ply -o out3.ply --png out3.png"), "bad.ply");
  CHECK_FALSE(fs::exists(at("out3.ply")));
  CHECK_FALSE(fs::exists(at("out3.png")));

  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o out4.npy"), "out4.npy");
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o no/such/dir/out5.ply"), "out5.ply");

  check_one_line_failure(run_dvs("train --model ms7 --train train.ply --out r1"), "ms7");
  check_one_line_failure(run_dvs("train --model voxnet --train nothere.ply --out r2"), "nothere.ply");
  CHECK_FALSE(fs::exists(at("r2")));
  check_one_line_failure(run_dvs(std::string(train_args) + " --out run"), "already holds");
  check_one_line_failure(run_dvs("train --model voxnet --train train.ply --class-map nomap.csv --out r3"), "nomap.csv");
  std::ofstream(at("typo.json")) << "{\"epoch\": 3}";
  check_one_line_failure(run_dvs("train --config typo.json --train train.ply --out r4"), "unknown setting 'epoch'");
  check_one_line_failure(run_dvs("train --resume nowhere"), "nowhere");
  check_one_line_failure(run_dvs("train --model voxnet --train train.ply --sampling-exponent 2 --out r5"),
                         "sampling_exponent must lie in [0, 1]");
  CHECK_FALSE(fs::exists(at("r5")));
  check_one_line_failure(run_dvs(std::string(train_args) + " --sparsify 0 --out r6"), "--sparsify: the least share kept must lie in (0, 1], got 0");
  check_one_line_failure(run_dvs(std::string(train_args) + " --sparsify 0.5 --no-augment --out r6"), "--no-augment switches them all off");
  check_one_line_failure(run_dvs(std::string(train_args) + " --mix 0 --out r6"), "--mix: the probability must lie in (0, 1], got 0");
  check_one_line_failure(run_dvs(std::string(train_args) + " --mix 0.5 --no-augment --out r6"), "--no-augment switches them all off");
  CHECK_FALSE(fs::exists(at("r6")));

  check_one_line_failure(run_dvs("eval --pred train.ply --truth val.ply --class-map synthetic_street"), "points");
  check_one_line_failure(run_dvs("info nothing.ply"), "nothing.ply");
  check_one_line_failure(run_dvs("plot run/config.json -o p.png"), "val_miou");
  CHECK_FALSE(fs::exists(at("p.png")));
}

TEST_CASE("dvs classify to LAS: ASPRS codes, dvs_class and confidence by name; a LAS input is copied") {
  prepare();
  const Result r = run_dvs("classify --model run/best.safetensors val.ply -o c.las --cell 1");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  const Result info = run_dvs("info c.las");
  for (const char* a : {"dvs_class", "confidence", "label"}) CHECK_MESSAGE(contains(info.out, a), a);
  // eval reads dvs_class (the class indices), not the codes (ground 2 ... car 68) of the classification.
  const Result e = run_dvs("eval --pred c.las --truth val.ply --class-map synthetic_street");
  CHECK_MESSAGE(e.status == 0, e.err);
  // LAS in, LAS out: the copy (c.las holds millimetre coordinates, so its classes may differ a little).
  const Result copy = run_dvs("classify --model run/best.safetensors c.las -o c2.las --cell 1 --probabilities");
  REQUIRE_MESSAGE(copy.status == 0, copy.err);
  const Result info2 = run_dvs("info c2.las");
  for (const char* a : {"dvs_class", "confidence", "prob_ground", "input_label"}) CHECK_MESSAGE(contains(info2.out, a), a);
  const Result e2 = run_dvs("eval --pred c2.las --truth val.ply --class-map synthetic_street");
  CHECK_MESSAGE(e2.status == 0, e2.err);
  CHECK(contains(e2.out, "mIoU"));
}

TEST_CASE("dvs classify --out-of-core writes the in-memory path's LAS; a low --memory-limit chooses it") {
  prepare();
  REQUIRE(run_dvs("classify --model run/best.safetensors val.ply -o ooc_in.las --cell 1 --no-refine").status == 0);
  const Result memory = run_dvs("classify --model run/best.safetensors ooc_in.las -o ooc_memory.las --cell 1 --refine 0.5 --tile 3");
  REQUIRE_MESSAGE(memory.status == 0, memory.err);
  CHECK_FALSE(contains(memory.err, "out of core"));
  const Result forced =
      run_dvs("classify --model run/best.safetensors ooc_in.las -o ooc_forced.las --cell 1 --refine 0.5 --tile 3 --out-of-core");
  REQUIRE_MESSAGE(forced.status == 0, forced.err);
  CHECK(contains(forced.err, "out of core (--out-of-core); work folder ooc_forced.las.dvs-work"));
  CHECK(contains(forced.err, "time: reading "));
  CHECK(contains(forced.err, "points/s"));
  CHECK_FALSE(fs::exists(at("ooc_forced.las.dvs-work")));  // removed once the output is written
  // Same records, fields and header: the copy of the same input with the same classes and confidences.
  CHECK(slurp(at("ooc_forced.las")) == slurp(at("ooc_memory.las")));
  CHECK(forced.out == memory.out);  // the class histogram

  const Result chosen = run_dvs(
      "classify --model run/best.safetensors ooc_in.las -o ooc_chosen.las --cell 1 --refine 0.5 --tile 3 --memory-limit 3MB "
      "--work-dir chosen_work");
  REQUIRE_MESSAGE(chosen.status == 0, chosen.err);
  CHECK(contains(chosen.err, "out of core (in memory it would take about"));
  CHECK(slurp(at("ooc_chosen.las")) == slurp(at("ooc_memory.las")));
  CHECK_FALSE(fs::exists(at("chosen_work")));

  check_one_line_failure(run_dvs("classify --model run/best.safetensors ooc_in.las -o ooc.ply --out-of-core"),
                         "writes a LAS input's classification as LAS, a binary PLY input's as PLY and a text input's as text only");
  CHECK_FALSE(fs::exists(at("ooc.ply")));
  check_one_line_failure(run_dvs("classify --model run/best.safetensors val.ply -o ooc2.las --out-of-core --probabilities"),
                         "--probabilities: is not available out of core");

  // A binary PLY input: its copy with class and confidence appended, the in-memory labels.
  const Result ply_memory = run_dvs("classify --model run/best.safetensors val.ply -o ooc_memory.ply --cell 1 --refine 0.5 --tile 3");
  REQUIRE_MESSAGE(ply_memory.status == 0, ply_memory.err);
  const Result ply_forced =
      run_dvs("classify --model run/best.safetensors val.ply -o ooc_forced.ply --cell 1 --refine 0.5 --tile 3 --out-of-core");
  REQUIRE_MESSAGE(ply_forced.status == 0, ply_forced.err);
  CHECK(ply_forced.out == ply_memory.out);
  const dvs::PointCloud memory_ply = dvs::read_ply(at("ooc_memory.ply")), forced_ply = dvs::read_ply(at("ooc_forced.ply"));
  const dvs::PointCloud input = dvs::read_ply(at("val.ply"));
  REQUIRE(forced_ply.size() == input.size());
  CHECK(forced_ply.labels == memory_ply.labels);
  CHECK(forced_ply.find_attribute("confidence")->values == memory_ply.find_attribute("confidence")->values);
  CHECK(forced_ply.find_attribute("label")->values == std::vector<float>(input.labels.begin(), input.labels.end()));
  CHECK(forced_ply.x == input.x);

  // Text in, text out: the in-memory path's lines, from the input read again in chunks.
  REQUIRE(run_dvs("classify --model run/best.safetensors val.ply -o ooc_in.csv --cell 1 --no-refine").status == 0);
  const Result csv_memory = run_dvs("classify --model run/best.safetensors ooc_in.csv -o ooc_memory.csv --cell 1 --refine 0.5 --tile 3");
  REQUIRE_MESSAGE(csv_memory.status == 0, csv_memory.err);
  const Result csv_forced =
      run_dvs("classify --model run/best.safetensors ooc_in.csv -o ooc_forced.csv --cell 1 --refine 0.5 --tile 3 --out-of-core");
  REQUIRE_MESSAGE(csv_forced.status == 0, csv_forced.err);
  CHECK(csv_forced.out == csv_memory.out);
  CHECK(slurp(at("ooc_forced.csv")) == slurp(at("ooc_memory.csv")));
}
