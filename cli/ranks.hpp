#pragma once
// Ranks: the MPI ranks this `dvs` runs among (`mpirun -np R dvs train ...`), or this process alone.
//
// MPI is initialised only when a launcher started the process (Open MPI's mpirun sets
// OMPI_COMM_WORLD_SIZE, MPICH's PMI_SIZE, PMIx launchers PMIX_RANK), so a plain `dvs` never pays
// for it nor prints its warnings. Built without MPI (DVS_WITH_MPI=OFF, or no MPI found), a dvs
// that finds itself one of several ranks stops before any work: each rank would otherwise do the
// whole job and write the same files at once.
#include <stdlib.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <thread>

#include "dvs/core/batch_reduction.hpp"
#include "dvs/core/error.hpp"
#if DVS_CLI_MPI
#include "dvs/mpi/mpi_reduction.hpp"
#endif

namespace dvs_cli {

class Ranks {
 public:
  /// The ranks of this process (started once, by main()).
  static Ranks& get() {
    static Ranks ranks;
    return ranks;
  }

  /// Joins the launcher's ranks if one started this process.
  void start(int& argc, char**& argv) {
    const int launched = launched_ranks();
    if (launched < 1) return;
#if DVS_CLI_MPI
    int provided = 0;
    MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);  // worker threads never call MPI
    started_ = true;
    reduction_ = std::make_unique<dvs::MpiReduction>(MPI_COMM_WORLD);
    rank_ = reduction_->rank();
    size_ = reduction_->workers();
    share_cores();
#else
    (void)argc, (void)argv;
    if (launched > 1)
      dvs::fail("dvs", "started as one of " + std::to_string(launched) +
                           " MPI ranks, but this dvs was built without MPI (build with -DDVS_WITH_MPI=ON)");
#endif
  }

  int rank() const { return rank_; }
  int size() const { return size_; }
  /// Rank 0 prints and writes; the others compute their shares.
  bool leader() const { return rank_ == 0; }
  /// The sums over the ranks; null when this process runs alone (or is the only rank).
  const dvs::BatchReduction* reduction() const { return size_ > 1 ? reduction_.get() : nullptr; }

  /// A subcommand that does not spread its work over ranks refuses to run on several.
  void require_alone(const std::string& subcommand) const {
    if (size_ > 1)
      dvs::fail("mpirun", "dvs " + subcommand + " does not run over MPI ranks (only train and classify do); run it alone");
  }

  /// Ends the job on every rank after this one failed (the others may wait in a collective).
  [[noreturn]] void abort(int status) {
#if DVS_CLI_MPI
    if (started_ && size_ > 1) MPI_Abort(MPI_COMM_WORLD, status);
#endif
    std::exit(status);
  }

  ~Ranks() {
#if DVS_CLI_MPI
    reduction_.reset();
    if (started_) MPI_Finalize();
#endif
  }

 private:
  Ranks() = default;

#if DVS_CLI_MPI
  /// Ranks on one machine share its cores: unless DVS_THREADS says otherwise, each takes its share
  /// (the thread pool and the voxelizer read DVS_THREADS), rather than every rank every core.
  void share_cores() {
    MPI_Comm node = MPI_COMM_NULL;
    MPI_Comm_split_type(MPI_COMM_WORLD, MPI_COMM_TYPE_SHARED, rank_, MPI_INFO_NULL, &node);
    int on_node = 1;
    MPI_Comm_size(node, &on_node);
    MPI_Comm_free(&node);
    if (on_node < 2 || std::getenv("DVS_THREADS") != nullptr) return;
    const int cores = std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
    const int share = std::max(1, cores / on_node);
    ::setenv("DVS_THREADS", std::to_string(share).c_str(), 1);
    if (rank_ == 0)
      std::fprintf(stderr, "%d ranks on this machine of %d cores: %d thread(s) each (DVS_THREADS sets another count)\n",
                   on_node, cores, share);
  }
#endif

  /// The launcher's rank count, 0 when no launcher started this process.
  static int launched_ranks() {
    for (const char* name : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
      if (const char* v = std::getenv(name); v != nullptr && *v != '\0') return std::atoi(v);
    if (std::getenv("PMIX_RANK") != nullptr) return 1;
    return 0;
  }

  std::unique_ptr<dvs::BatchReduction> reduction_;
  bool started_ = false;
  int rank_ = 0, size_ = 1;
};

}  // namespace dvs_cli
