#pragma once
/// \file
/// ClassBalancedSampler: the training centres of one epoch, N points per class (the paper: 1000).
///
/// Optionally between balanced and natural: with a frequency exponent b, class c gets n_c draws
/// proportional to (its point count)^b, the total kept at C*N (b = 0: N each, the paper; b = 1:
/// the data's own frequencies; rounding by largest remainder, at least one draw per class). The
/// balanced draw shows the network a 0.1 % class as often as the ground, so it learns equal
/// priors that the prior correction then has to undo; b in between trades that off.
///
/// Each epoch draws anew: a class with at least n_c points gives n_c distinct points (without
/// replacement), a smaller class gives n_c draws with replacement; all draws are then shuffled
/// across classes. Classes with no points are skipped and listed by empty_classes(), so the caller
/// can report them. epoch(e) is a pure function of (seed, e): every rank of a data-parallel run
/// computes the same list and takes its shard (epoch_shard()).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/random.hpp"

namespace dvs {

class ClassBalancedSampler {
 public:
  /// `classes[i]` is point i's class in 0..num_classes-1, or -1 (ignored: never drawn).
  /// Throws dvs::error for a class outside -1..num_classes-1, a non-positive per_class or a
  /// frequency_exponent outside [0, 1].
  ClassBalancedSampler(std::span<const std::int32_t> classes, index_t num_classes, index_t per_class,
                       std::uint64_t seed, double frequency_exponent = 0.0)
      : per_class_(per_class), seed_(seed), members_(static_cast<std::size_t>(num_classes > 0 ? num_classes : 0)) {
    if (num_classes <= 0) fail("ClassBalancedSampler", "num_classes must be positive");
    if (per_class <= 0) fail("ClassBalancedSampler", "per_class must be positive, got " + std::to_string(per_class));
    if (!(frequency_exponent >= 0.0 && frequency_exponent <= 1.0))
      fail("ClassBalancedSampler", "frequency_exponent must lie in [0, 1], got " + std::to_string(frequency_exponent));
    for (std::size_t i = 0; i < classes.size(); ++i) {
      const std::int32_t c = classes[i];
      if (c == -1) continue;
      if (c < -1 || c >= num_classes)
        fail("ClassBalancedSampler", "point " + std::to_string(i) + " has class " + std::to_string(c) +
                                         ", outside -1.." + std::to_string(num_classes - 1));
      members_[static_cast<std::size_t>(c)].push_back(static_cast<index_t>(i));
    }
    for (std::size_t c = 0; c < members_.size(); ++c)
      if (members_[c].empty()) empty_.push_back(static_cast<index_t>(c));
    allocate_draws(frequency_exponent);
  }

  index_t num_classes() const { return static_cast<index_t>(members_.size()); }
  index_t per_class() const { return per_class_; }
  /// Points of class c in the data.
  index_t class_size(index_t c) const { return static_cast<index_t>(members_.at(static_cast<std::size_t>(c)).size()); }
  /// Classes with no point: they are skipped in every epoch.
  const std::vector<index_t>& empty_classes() const { return empty_; }
  bool has_empty_classes() const { return !empty_.empty(); }
  /// Draws of class c per epoch: per_class when balanced, 0 for an empty class.
  index_t draws(index_t c) const { return draws_.at(static_cast<std::size_t>(c)); }
  /// Length of every epoch: per_class times the number of non-empty classes.
  index_t epoch_size() const { return per_class_ * (num_classes() - static_cast<index_t>(empty_.size())); }

  /// The shuffled point indices of epoch e (deterministic for (seed, e)).
  std::vector<index_t> epoch(std::uint64_t e) const {
    std::vector<index_t> out;
    out.reserve(static_cast<std::size_t>(epoch_size()));
    std::vector<index_t> pool;
    for (std::size_t c = 0; c < members_.size(); ++c) {
      const auto& m = members_[c];
      if (m.empty()) continue;
      Rng rng = Rng(seed_).split(e).split(c);  // one stream per (epoch, class): classes stay independent
      const auto n = static_cast<std::uint64_t>(m.size());
      const index_t want = draws_[c];
      if (static_cast<index_t>(n) >= want) {
        // Partial Fisher-Yates: the first `want` entries become a uniform draw without replacement.
        pool.assign(m.begin(), m.end());
        for (index_t k = 0; k < want; ++k) {
          const auto j = static_cast<std::size_t>(k) + static_cast<std::size_t>(rng.below(n - static_cast<std::uint64_t>(k)));
          std::swap(pool[static_cast<std::size_t>(k)], pool[j]);
          out.push_back(pool[static_cast<std::size_t>(k)]);
        }
      } else {
        for (index_t k = 0; k < want; ++k) out.push_back(m[static_cast<std::size_t>(rng.below(n))]);
      }
    }
    Rng shuffle = Rng(seed_).split(e).split(~std::uint64_t{0});
    for (std::size_t i = out.size(); i > 1; --i) std::swap(out[i - 1], out[static_cast<std::size_t>(shuffle.below(i))]);
    return out;
  }

  /// Rank `rank`'s contiguous share of epoch(e) among `ranks` (sizes differ by at most one).
  std::vector<index_t> epoch_shard(std::uint64_t e, index_t rank, index_t ranks) const {
    if (ranks <= 0 || rank < 0 || rank >= ranks)
      fail("ClassBalancedSampler::epoch_shard", "rank " + std::to_string(rank) + " of " + std::to_string(ranks));
    const auto all = epoch(e);
    const auto n = static_cast<index_t>(all.size());
    const index_t begin = n * rank / ranks, end = n * (rank + 1) / ranks;
    return {all.begin() + begin, all.begin() + end};
  }

 private:
  // n_c = total * size_c^b / sum(size^b), floored, the remainder going to the largest fractions
  // (lower class first on ties); a class left at 0 takes one draw from the largest.
  void allocate_draws(double b) {
    draws_.assign(members_.size(), 0);
    const index_t total = epoch_size();
    if (b == 0.0) {  // exact, and independent of floating point
      for (std::size_t c = 0; c < members_.size(); ++c) draws_[c] = members_[c].empty() ? 0 : per_class_;
      return;
    }
    std::vector<double> share(members_.size(), 0.0);
    double sum = 0.0;
    for (std::size_t c = 0; c < members_.size(); ++c)
      if (!members_[c].empty()) sum += share[c] = std::pow(static_cast<double>(members_[c].size()), b);
    std::vector<std::pair<double, std::size_t>> fraction;
    index_t given = 0;
    for (std::size_t c = 0; c < members_.size(); ++c) {
      if (members_[c].empty()) continue;
      const double q = static_cast<double>(total) * share[c] / sum;
      draws_[c] = static_cast<index_t>(std::floor(q));
      given += draws_[c];
      fraction.emplace_back(-(q - std::floor(q)), c);
    }
    std::sort(fraction.begin(), fraction.end());
    for (std::size_t k = 0; given < total && k < fraction.size(); ++k, ++given) ++draws_[fraction[k].second];
    for (std::size_t c = 0; c < members_.size(); ++c)
      if (!members_[c].empty() && draws_[c] == 0) {
        --*std::max_element(draws_.begin(), draws_.end());
        draws_[c] = 1;
      }
  }

  index_t per_class_;
  std::uint64_t seed_;
  std::vector<std::vector<index_t>> members_;
  std::vector<index_t> empty_;
  std::vector<index_t> draws_;
};

}  // namespace dvs
