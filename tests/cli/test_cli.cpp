// The `dvs` program end to end on tiny synthetic streets: every subcommand, the resume of an
// interrupted run, and the one-line errors (non-zero exit, no partial output) for bad input.
#include <doctest/doctest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <sys/wait.h>

namespace fs = std::filesystem;

namespace {

struct Result {
  int status = -1;
  std::string out, err;
};

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

const std::string& folder() {
  static const std::string f = [] {
    const auto p = fs::temp_directory_path() / "dvs_cli_test";
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
  }();
  return f;
}

std::string at(const std::string& name) { return folder() + "/" + name; }

/// Runs `dvs ARGS` in the test folder, capturing stdout and stderr.
Result dvs(const std::string& args) {
  const std::string cmd = "cd '" + folder() + "' && '" DVS_CLI_PROGRAM "' " + args + " > cli.out 2> cli.err";
  const int raw = std::system(cmd.c_str());
  Result r;
  r.status = WIFEXITED(raw) ? WEXITSTATUS(raw) : -1;
  r.out = slurp(at("cli.out"));
  r.err = slurp(at("cli.err"));
  return r;
}

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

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
  REQUIRE(dvs("synth --seed 1 --small --length 10 -o train.ply").status == 0);
  REQUIRE(dvs("synth --seed 2 --small --length 10 -o val.ply").status == 0);
  const Result r = dvs("train --model voxnet --class-map synthetic_street --train train.ply --val val.ply --out run "
                       "--epochs 2 --points-per-class 4 --batch-size 8 --val-cell 2 --seed 3 --threads 1");
  REQUIRE_MESSAGE(r.status == 0, r.err);
}

const char* const train_args =
    "train --model voxnet --train train.ply --epochs 2 --points-per-class 4 --batch-size 8 --seed 4 --threads 1";

}  // namespace

TEST_CASE("dvs --help and every subcommand's --help list their options") {
  const Result top = dvs("--help");
  CHECK(top.status == 0);
  for (const char* sub : {"train", "classify", "eval", "info", "synth", "plot"}) CHECK(contains(top.out, sub));
  CHECK(contains(dvs("train --help").out, "--points-per-class"));
  CHECK(contains(dvs("classify --help").out, "--png"));
  CHECK(contains(dvs("eval --help").out, "--truth"));
  CHECK(dvs("").status != 0);  // a subcommand is required
}

TEST_CASE("dvs synth and dvs info describe a street") {
  prepare();
  const Result info = dvs("info train.ply");
  CHECK(info.status == 0);
  CHECK(contains(info.out, "format:     PLY"));
  CHECK(contains(info.out, "labels:     "));
  const Result bad = dvs("synth --seed 1 --length 3 -o short.ply");
  check_one_line_failure(bad, "length");
  CHECK_FALSE(fs::exists(at("short.ply")));
}

TEST_CASE("dvs train writes a run folder; dvs info reads its checkpoint; dvs plot draws its curve") {
  prepare();
  for (const char* f : {"config.json", "last.safetensors", "best.safetensors", "metrics.csv", "state.json"})
    CHECK_MESSAGE(fs::exists(at(std::string("run/") + f)), f);
  const std::string csv = slurp(at("run/metrics.csv"));
  CHECK(std::count(csv.begin(), csv.end(), '\n') == 3);
  const Result info = dvs("info run/best.safetensors");
  CHECK(info.status == 0);
  CHECK(contains(info.out, "model:       VoxNet"));
  CHECK(contains(info.out, "classes:     9"));
  CHECK(contains(info.out, "pedestrian"));
  CHECK(contains(info.out, "parameters:  "));
  const Result plot = dvs("plot run/metrics.csv -o curve.png");
  CHECK(plot.status == 0);
  CHECK(slurp(at("curve.png")).substr(1, 3) == "PNG");
}

TEST_CASE("dvs train --stop-after 1 then --resume gives the uninterrupted run's weights") {
  prepare();
  REQUIRE(dvs(std::string(train_args) + " --out whole").status == 0);
  REQUIRE(dvs(std::string(train_args) + " --out cut --stop-after 1").status == 0);
  CHECK(contains(slurp(at("cut/metrics.csv")), "\n1,"));
  CHECK_FALSE(contains(slurp(at("cut/metrics.csv")), "\n2,"));
  const Result resumed = dvs("train --resume cut");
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
}

TEST_CASE("dvs classify labels every point; dvs eval scores it") {
  prepare();
  const Result r = dvs("classify --model run/best.safetensors val.ply -o classified.ply --colour --png top.png --cell 1");
  REQUIRE_MESSAGE(r.status == 0, r.err);
  const Result info = dvs("info classified.ply");
  const Result truth = dvs("info val.ply");
  const auto points_line = [](const std::string& s) { return s.substr(s.find("points:"), s.find('\n', s.find("points:")) - s.find("points:")); };
  CHECK(points_line(info.out) == points_line(truth.out));
  for (const char* a : {"confidence", "red", "green", "blue", "label "}) CHECK_MESSAGE(contains(info.out, a), a);
  CHECK(slurp(at("top.png")).substr(1, 3) == "PNG");

  const Result e = dvs("eval --pred classified.ply --truth val.ply --class-map synthetic_street --csv m.csv --json m.json --png cm.png");
  REQUIRE_MESSAGE(e.status == 0, e.err);
  CHECK(contains(e.out, "ground"));
  CHECK(contains(e.out, "mIoU"));
  CHECK(contains(slurp(at("m.csv")), "mean_iou"));
  CHECK(contains(slurp(at("m.json")), "\"matrix\""));
  CHECK(slurp(at("cm.png")).substr(1, 3) == "PNG");
}

TEST_CASE("bad arguments and bad files: one line naming the problem, exit 1, no output left") {
  prepare();
  check_one_line_failure(dvs("classify --model missing.safetensors val.ply -o out1.ply"), "missing.safetensors");
  CHECK_FALSE(fs::exists(at("out1.ply")));

  std::ofstream(at("broken.safetensors")) << "not a checkpoint";
  check_one_line_failure(dvs("classify --model broken.safetensors val.ply -o out2.ply"), "broken.safetensors");
  CHECK_FALSE(fs::exists(at("out2.ply")));

  std::ofstream(at("bad.ply")) << "ply\nformat binary_little_endian 1.0\nelement vertex 99\nproperty float x\nend_header\nxx";
  check_one_line_failure(dvs("classify --model run/best.safetensors bad.ply -o out3.ply --png out3.png"), "bad.ply");
  CHECK_FALSE(fs::exists(at("out3.ply")));
  CHECK_FALSE(fs::exists(at("out3.png")));

  check_one_line_failure(dvs("classify --model run/best.safetensors val.ply -o out4.npy"), "out4.npy");
  check_one_line_failure(dvs("classify --model run/best.safetensors val.ply -o no/such/dir/out5.ply"), "out5.ply");

  check_one_line_failure(dvs("train --model ms7 --train train.ply --out r1"), "ms7");
  check_one_line_failure(dvs("train --model voxnet --train nothere.ply --out r2"), "nothere.ply");
  CHECK_FALSE(fs::exists(at("r2")));
  check_one_line_failure(dvs(std::string(train_args) + " --out run"), "already holds");
  check_one_line_failure(dvs("train --model voxnet --train train.ply --class-map nomap.csv --out r3"), "nomap.csv");
  std::ofstream(at("typo.json")) << "{\"epoch\": 3}";
  check_one_line_failure(dvs("train --config typo.json --train train.ply --out r4"), "unknown setting 'epoch'");
  check_one_line_failure(dvs("train --resume nowhere"), "nowhere");

  check_one_line_failure(dvs("eval --pred train.ply --truth val.ply --class-map synthetic_street"), "points");
  check_one_line_failure(dvs("info nothing.ply"), "nothing.ply");
  check_one_line_failure(dvs("plot run/config.json -o p.png"), "val_miou");
  CHECK_FALSE(fs::exists(at("p.png")));
}
