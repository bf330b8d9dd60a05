#pragma once
/// \file
/// MpiReduction: BatchReduction over the ranks of an MPI communicator (MPI_Allreduce, MPI_SUM).
///
/// The one header of dvs that includes <mpi.h>: a program that trains over MPI includes it and
/// links MPI (CMake: find_package(MPI), MPI::MPI_CXX); nothing else in the library changes.
/// The caller initialises and finalises MPI. Sums run in place; arrays above 2^31 - 1 elements go
/// in chunks (MPI counts are int). Floats are summed in float, as the gradients are stored; that
/// every rank then holds the same weights bit for bit is checked by tests/mpi (Open MPI 4.1).
#include <mpi.h>

#include <algorithm>
#include <climits>
#include <span>
#include <string>

#include "dvs/core/batch_reduction.hpp"
#include "dvs/core/error.hpp"

namespace dvs {

class MpiReduction final : public BatchReduction {
 public:
  explicit MpiReduction(MPI_Comm comm = MPI_COMM_WORLD) : comm_(comm) {
    check(MPI_Comm_rank(comm_, &rank_), "MPI_Comm_rank");
    check(MPI_Comm_size(comm_, &workers_), "MPI_Comm_size");
  }

  void sum(std::span<double> values) const override { all_reduce(values.data(), values.size(), MPI_DOUBLE); }
  void sum(std::span<float> values) const override { all_reduce(values.data(), values.size(), MPI_FLOAT); }
  int rank() const override { return rank_; }
  int workers() const override { return workers_; }

 private:
  template <class T>
  void all_reduce(T* data, std::size_t count, MPI_Datatype type) const {
    for (std::size_t done = 0; done < count;) {
      const std::size_t n = std::min<std::size_t>(count - done, INT_MAX);
      check(MPI_Allreduce(MPI_IN_PLACE, data + done, static_cast<int>(n), type, MPI_SUM, comm_), "MPI_Allreduce");
      done += n;
    }
  }
  static void check(int code, const char* call) {
    if (code != MPI_SUCCESS) fail("MpiReduction", std::string(call) + " failed with MPI error " + std::to_string(code));
  }

  MPI_Comm comm_;
  int rank_ = 0, workers_ = 1;
};

}  // namespace dvs
