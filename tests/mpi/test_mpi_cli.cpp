// `mpirun -np R dvs train` and `mpirun -np R dvs classify` against the same commands run alone,
// on tiny synthetic streets with VoxNet (the library's step is checked in test_mpi_training).
//
// Training: with Adam's eps at 1e-2 (each step about lr * g / eps, linear in the gradient) the
// weights of 2 and 3 ranks equal those of one process to 1e-5 relative after one epoch (1e-4
// after two: see the test), and so do the epochs' losses; runs stopped on some ranks and resumed
// on others end where one process ends.
// Classification: the output file is the one process's, byte for byte. Errors: a subcommand that
// cannot spread its work refuses to run on several ranks, and a rank's failure ends the job
// (never a hang) with one line naming the rank.
#include <doctest/doctest.h>

#include <cstdio>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "dvs/io/safetensors.hpp"
#include "support/program_run.hpp"
#include "support/temp_dir.hpp"

namespace fs = std::filesystem;

namespace {

using Result = dvs::test::ProgramResult;
using dvs::test::slurp;

const std::string& folder() {
  static const dvs::test::TempDir scratch("mpi_cli");
  return scratch.path();
}

std::string at(const std::string& name) { return folder() + "/" + name; }

bool contains(const std::string& s, const std::string& part) { return s.find(part) != std::string::npos; }

/// `dvs ARGS` in the test folder, alone (ranks 0) or under mpiexec with that many ranks; a job
/// that hangs is killed after two minutes (status 124).
Result run_dvs(int ranks, const std::string& args) {
  const std::string launcher = ranks > 0 ? "'" DVS_MPIEXEC "' -np " + std::to_string(ranks) + " " : "";
  return dvs::test::run_in_folder(folder(), "timeout 120 " + launcher + "'" DVS_CLI_PROGRAM "' " + args);
}

void prepare() {
  static bool done = false;
  if (done) return;
  done = true;
  REQUIRE(run_dvs(0, "synth --seed 1 --small --length 10 -o train.ply").status == 0);
  REQUIRE(run_dvs(0, "synth --seed 2 --small --length 10 -o val.ply").status == 0);
}

// 9 classes x 4 centres = 36 a epoch: batches of 8, 8, 8, 8 and 4, so 3 ranks take 2 + 3 + 3.
const std::string train_args =
    "train --model voxnet --class-map synthetic_street --train train.ply --val val.ply --epochs 2 --points-per-class 4 "
    "--batch-size 8 --val-cell 2 --prior-cell 2 --seed 3 --threads 1 --adam-eps 0.01";

/// max |a - b| / max |b| over every float tensor of two checkpoints (1 where their tensors differ).
double weight_difference(const std::string& a_path, const std::string& b_path) {
  const dvs::SafetensorsFile a = dvs::SafetensorsFile::read(a_path), b = dvs::SafetensorsFile::read(b_path);
  if (a.entries().size() != b.entries().size()) return 1.0;
  double diff = 0.0, scale = 0.0;
  for (const auto& [name, entry] : b.entries()) {
    if (entry.dtype != "F32") continue;
    if (!a.contains(name)) return 1.0;
    const std::vector<float> x = a.floats(name), y = b.floats(name);
    if (x.size() != y.size()) return 1.0;
    for (std::size_t i = 0; i < x.size(); ++i) {
      diff = std::max(diff, std::abs(static_cast<double>(x[i]) - y[i]));
      scale = std::max(scale, std::abs(static_cast<double>(y[i])));
    }
  }
  return scale > 0.0 ? diff / scale : diff;
}

/// Column `column` of every data row of a metrics.csv.
std::vector<double> metrics_column(const std::string& path, std::size_t column) {
  std::vector<double> out;
  std::stringstream s(slurp(path));
  std::string line;
  std::getline(s, line);  // header
  while (std::getline(s, line)) {
    std::stringstream fields(line);
    std::string field;
    for (std::size_t k = 0; k <= column; ++k) std::getline(fields, field, ',');
    out.push_back(std::stod(field));
  }
  return out;
}

double relative_gap(const std::vector<double>& a, const std::vector<double>& b) {
  if (a.size() != b.size() || a.empty()) return 1.0;
  double gap = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) gap = std::max(gap, std::abs(a[i] - b[i]) / std::max(std::abs(b[i]), 1e-12));
  return gap;
}

}  // namespace

TEST_CASE("mpirun dvs train on 2 and 3 ranks trains the weights of one process; a resume may use any rank count") {
  prepare();
  const Result alone = run_dvs(0, train_args + " --out alone");
  REQUIRE_MESSAGE(alone.status == 0, alone.err);
  REQUIRE(run_dvs(0, train_args + " --out alone_cut --stop-after 1").status == 0);
  // The measure can fail: another seed's weights are far from these.
  std::string other_seed = train_args;
  other_seed.replace(other_seed.find("--seed 3"), 8, "--seed 4");
  REQUIRE(run_dvs(0, other_seed + " --out other_seed").status == 0);
  CHECK(weight_difference(at("other_seed/last.safetensors"), at("alone/last.safetensors")) > 1e-2);
  for (const int ranks : {2, 3}) {
    CAPTURE(ranks);
    const std::string run = "ranks" + std::to_string(ranks), cut = "cut" + std::to_string(ranks);
    const Result r = run_dvs(ranks, train_args + " --out " + run);
    REQUIRE_MESSAGE(r.status == 0, r.err);
    CHECK(contains(r.err, "training over " + std::to_string(ranks) + " MPI ranks"));
    // Rank 0 alone reports: one line per epoch, as one process prints them.
    CHECK(std::count(r.out.begin(), r.out.end(), '\n') == std::count(alone.out.begin(), alone.out.end(), '\n'));
    CHECK(slurp(at(run + "/config.json")) == slurp(at("alone/config.json")));
    CHECK(relative_gap(metrics_column(at(run + "/metrics.csv"), 1), metrics_column(at("alone/metrics.csv"), 1)) < 1e-5);
    // After one epoch (5 steps) to 1e-5. The second epoch's five steps may let the rounding
    // grow: a bias's gradient is a sum over every voxel of the batch whose terms cancel, the
    // shares group it differently, and Adam at eps 1e-2 moves a weight by 0.1 g, so the rounding
    // of g itself accumulates (1.2e-7 measured for 3 ranks on one thread, 2.9e-5 with 2-thread pools).
    REQUIRE(run_dvs(ranks, train_args + " --out " + cut + " --stop-after 1").status == 0);
    const double first = weight_difference(at(cut + "/last.safetensors"), at("alone_cut/last.safetensors"));
    const double both = weight_difference(at(run + "/last.safetensors"), at("alone/last.safetensors"));
    MESSAGE("ranks " << ranks << ": weights differ by " << first << " (epoch 1) and " << both << " (epoch 2) of the largest");
    CHECK(first < 1e-5);
    CHECK(both < 1e-4);
  }
  // Stopped after one epoch on 2 ranks, resumed by one process: the same end.
  const Result resumed = run_dvs(0, "train --resume cut2");
  REQUIRE_MESSAGE(resumed.status == 0, resumed.err);
  CHECK(weight_difference(at("cut2/last.safetensors"), at("alone/last.safetensors")) < 1e-4);
  // Stopped on 3 ranks, resumed on 2 and extended to a third epoch, as one process extends its own.
  REQUIRE(run_dvs(0, "train --resume alone --epochs 3").status == 0);
  const Result extended = run_dvs(2, "train --resume cut3 --epochs 3");
  REQUIRE_MESSAGE(extended.status == 0, extended.err);
  CHECK(contains(extended.out, "epoch 3/3"));
  CHECK(weight_difference(at("cut3/last.safetensors"), at("alone/last.safetensors")) < 1e-4);
}

TEST_CASE("mpirun dvs classify on 2 and 3 ranks writes the one process's file, byte for byte") {
  prepare();
  if (!fs::exists(at("alone/best.safetensors")))
    REQUIRE(run_dvs(0, train_args + " --out alone").status == 0);
  // Small tiles, so that each pass (1 m, then refined at 0.5 and 0.25 m) has many to deal out.
  const std::string args = "classify --model alone/best.safetensors val.ply --tile 3 --probabilities --threads 1 -o ";
  const Result alone = run_dvs(0, args + "alone.ply --profile alone.json");
  REQUIRE_MESSAGE(alone.status == 0, alone.err);
  for (const int ranks : {2, 3}) {
    CAPTURE(ranks);
    const std::string out = "ranks" + std::to_string(ranks) + ".ply";
    const Result r = run_dvs(ranks, args + out + " --profile ranks.json");
    REQUIRE_MESSAGE(r.status == 0, r.err);
    CHECK(contains(r.err, "classifying over " + std::to_string(ranks) + " MPI ranks"));
    CHECK(slurp(at(out)) == slurp(at("alone.ply")));
    CHECK(r.out == alone.out);  // the class histogram, printed once
    CHECK(contains(slurp(at("ranks.json")), "\"ranks\": " + std::to_string(ranks)));
  }
  CHECK(contains(slurp(at("alone.json")), "\"ranks\": 1"));
}

TEST_CASE("mpirun dvs classify --out-of-core on 2 and 3 ranks writes the one process's file, byte for byte") {
  prepare();
  if (!fs::exists(at("alone/best.safetensors")))
    REQUIRE(run_dvs(0, train_args + " --out alone").status == 0);
  // The ranks share the work folder: rank 0 spills, each pass's tiles are dealt out, rank 0 writes.
  // On 3 ranks the priors are adapted too: rank 0 runs the EM between the passes.
  const std::string args = "classify --model alone/best.safetensors val.ply --tile 3 --threads 1 --out-of-core";
  for (const auto& [ranks, extra] : {std::pair<int, std::string>{2, ""}, std::pair<int, std::string>{3, " --adapt-priors"}}) {
    CAPTURE(ranks);
    const std::string alone_out = "ooc_alone" + std::to_string(ranks) + ".ply";
    const Result alone = run_dvs(0, args + extra + " -o " + alone_out);
    REQUIRE_MESSAGE(alone.status == 0, alone.err);
    const std::string out = "ooc_ranks" + std::to_string(ranks) + ".ply";
    const Result r = run_dvs(ranks, args + extra + " -o " + out);
    REQUIRE_MESSAGE(r.status == 0, r.err);
    CHECK(contains(r.err, "out of core"));
    if (!extra.empty()) CHECK(contains(r.err, "adapted class priors: "));
    // Rank 0 ran only its share of the tiles.
    const std::size_t at_share = r.err.find("rank 0 ran ");
    REQUIRE_MESSAGE(at_share != std::string::npos, r.err);
    long long share = 0, all = 0;
    REQUIRE(std::sscanf(r.err.c_str() + at_share, "rank 0 ran %lld of the %lld", &share, &all) == 2);
    CHECK(share > 0);
    CHECK(share * ranks <= all + all / 4);
    CHECK(slurp(at(out)) == slurp(at(alone_out)));
    CHECK(r.out == alone.out);
    CHECK_FALSE(fs::exists(at(out + ".dvs-work")));
  }
}

TEST_CASE("under mpirun, other subcommands refuse several ranks, and one rank's failure ends the job") {
  prepare();
  const Result info = run_dvs(2, "info train.ply");
  CHECK(info.status != 0);
  // Every rank refuses; the first to call MPI_Abort may end the others before they print, so
  // the line may be any rank's.
  CHECK((contains(info.err, "dvs info (rank 0 of 2): mpirun: dvs info does not run over MPI ranks") ||
         contains(info.err, "dvs info (rank 1 of 2): mpirun: dvs info does not run over MPI ranks")));
  // Rank 0 refuses a folder that holds a run while the others wait for it: the job must end.
  if (!fs::exists(at("alone/state.json"))) REQUIRE(run_dvs(0, train_args + " --out alone").status == 0);
  const Result taken = run_dvs(2, train_args + " --out alone");
  CHECK(taken.status != 0);
  CHECK(taken.status != 124);  // not ended by the timeout
  CHECK(contains(taken.err, "(rank 0 of 2)"));
  CHECK(contains(taken.err, "already holds a training run"));
  // One process alone under mpiexec is a plain run.
  const Result single = run_dvs(1, "info train.ply");
  CHECK_MESSAGE(single.status == 0, single.err);
}
