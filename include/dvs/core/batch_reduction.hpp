#pragma once
/// \file
/// BatchReduction: sums over the workers that share one training batch (data-parallel training).
///
/// In data-parallel training every worker (an MPI rank, say) holds the whole network and a share
/// of each step's batch. For the workers to take the step one process takes on the whole batch,
/// three things are summed over them: BatchNorm's batch statistics (synchronised BatchNorm), the
/// count of labelled samples that scales the loss, and the parameter gradients. The library only
/// sees this interface, so it needs no MPI; dvs/mpi/mpi_reduction.hpp implements it over MPI.
/// Every worker must make the same calls in the same order (they are collective).
#include <span>

namespace dvs {

class BatchReduction {
 public:
  virtual ~BatchReduction() = default;
  /// Replaces `values` on every worker by their element-wise sum over the workers.
  virtual void sum(std::span<double> values) const = 0;
  virtual void sum(std::span<float> values) const = 0;
  /// This worker's number, 0 .. workers() - 1.
  virtual int rank() const = 0;
  virtual int workers() const = 0;
};

}  // namespace dvs
