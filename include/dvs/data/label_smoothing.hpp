#pragma once
/// \file
/// Label smoothing: after classification every point takes the majority class of its k nearest
/// neighbours, itself included (MS3_DVS paper: a light kNN vote removes isolated errors, e.g.
/// salt-and-pepper labels inside a tree crown or along a facade).
///
/// The rule, which smooth_labels() and smooth_labels_ref() both implement exactly:
/// - The neighbourhood of point i is i itself followed by the k - 1 nearest *other* points, in
///   the order of (squared distance, index): equal distances (e.g. duplicate points) are broken
///   by the lower index, so the set never depends on the k-d tree. i comes first even when
///   duplicates of it exist, so k = 1 returns the input unchanged.
/// - With a radius r > 0, neighbours farther than r (squared distance > r^2) do not vote.
/// - The class with the most votes wins. Ties go to the tied class that comes first in the
///   neighbourhood order (whose nearest voter is nearest): since the point itself comes first,
///   that is its own class whenever it is among the tied ones (a label changes only by a clear
///   majority).
/// - A point whose input class is one of `kept_classes` keeps it (it still votes for the others):
///   a vote of its surroundings takes thin structures away, a wire's few points among a crown's.
/// Every point is decided from the input classes alone (one pass, no cascade), so the result
/// does not depend on the thread count either.
#include <algorithm>
#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "dvs/core/error.hpp"
#include "dvs/core/index.hpp"
#include "dvs/core/linkage.hpp"
#include "dvs/core/thread_pool.hpp"
#include "dvs/data/spatial_index.hpp"

namespace dvs {

struct SmoothingOptions {
  index_t k = 10;       ///< neighbourhood size, the point itself included (1: no change)
  float radius = 0.0f;  ///< neighbours farther than this (metres) do not vote; 0: no limit
  std::vector<std::int32_t> kept_classes;  ///< points of these classes are not relabelled
};

struct SmoothedLabels {
  std::vector<std::int32_t> classes;
  /// Per point, the nearest neighbourhood member that holds the chosen class (the point itself
  /// when its class stays), so per-class fields (confidence, colour) can be copied from it.
  std::vector<index_t> source;
  index_t changed = 0;  ///< points whose class differs from the input's
};

namespace detail {

/// The one squared distance both implementations sort by (written out, so that the tree's own
/// rounding never decides an order).
inline float smoothing_distance2(std::span<const float> xyz, index_t i, index_t j) {
  const auto a = static_cast<std::size_t>(3 * i), b = static_cast<std::size_t>(3 * j);
  const float dx = xyz[a] - xyz[b], dy = xyz[a + 1] - xyz[b + 1], dz = xyz[a + 2] - xyz[b + 2];
  return dx * dx + dy * dy + dz * dz;
}

inline void check_smoothing(index_t points, std::size_t classes, const SmoothingOptions& options) {
  if (options.k < 1) fail("smooth_labels", "k must be at least 1, got " + std::to_string(options.k));
  if (!(options.radius >= 0.0f)) fail("smooth_labels", "radius must be 0 (no limit) or positive");
  if (static_cast<index_t>(classes) != points)
    fail("smooth_labels", std::to_string(classes) + " classes for " + std::to_string(points) + " points");
}

inline bool kept_class(const SmoothingOptions& options, std::int32_t c) {
  return std::find(options.kept_classes.begin(), options.kept_classes.end(), c) != options.kept_classes.end();
}

/// The vote over `members` (point i first, then its neighbours in order), written into out[i].
/// `scratch` holds (class, position) pairs; reused across points to avoid allocations.
DVS_INLINE void vote(index_t i, std::span<const index_t> members, std::span<const std::int32_t> classes,
                     std::vector<std::pair<std::int32_t, index_t>>& scratch, SmoothedLabels& out);
#if DVS_BODIES
DVS_INLINE void vote(index_t i, std::span<const index_t> members, std::span<const std::int32_t> classes,
                     std::vector<std::pair<std::int32_t, index_t>>& scratch, SmoothedLabels& out) {
  scratch.clear();
  for (std::size_t p = 0; p < members.size(); ++p)
    scratch.emplace_back(classes[static_cast<std::size_t>(members[p])], static_cast<index_t>(p));
  std::sort(scratch.begin(), scratch.end());
  // One run per class; the most votes win, then the earliest position (0 is the point itself).
  std::int32_t best = classes[static_cast<std::size_t>(i)];
  index_t best_votes = 0, best_first = 0;
  for (std::size_t r = 0; r < scratch.size();) {
    std::size_t e = r;
    while (e < scratch.size() && scratch[e].first == scratch[r].first) ++e;
    const auto votes = static_cast<index_t>(e - r);
    const index_t first = scratch[r].second;  // the run is sorted by position
    if (votes > best_votes || (votes == best_votes && first < best_first))
      best = scratch[r].first, best_votes = votes, best_first = first;
    r = e;
  }
  out.classes[static_cast<std::size_t>(i)] = best;
  out.source[static_cast<std::size_t>(i)] = members[static_cast<std::size_t>(best_first)];
}
#endif  // DVS_BODIES

}  // namespace detail

/// Smooths `classes` (one per point of `index`, in its order) by the kNN vote described above.
/// Runs on the global thread pool (DVS_THREADS); the result is the same for any thread count.
DVS_INLINE SmoothedLabels smooth_labels(const SpatialIndex& index, std::span<const std::int32_t> classes,
                                        const SmoothingOptions& options = {});
#if DVS_BODIES
DVS_INLINE SmoothedLabels smooth_labels(const SpatialIndex& index, std::span<const std::int32_t> classes,
                                        const SmoothingOptions& options) {
  const index_t n = index.size();
  detail::check_smoothing(n, classes.size(), options);
  SmoothedLabels out;
  out.classes.assign(classes.begin(), classes.end());
  out.source.resize(static_cast<std::size_t>(n));
  for (index_t i = 0; i < n; ++i) out.source[static_cast<std::size_t>(i)] = i;
  if (options.k == 1 || n == 0) return out;
  index.prepare_knn();
  const std::span<const float> xyz = index.positions();
  const float r2 = options.radius * options.radius;
  parallel_for(n, [&](index_t begin, index_t end, int) {
    std::vector<index_t> found, members;
    std::vector<float> tree_d2;
    std::vector<std::pair<float, index_t>> others;
    std::vector<std::pair<std::int32_t, index_t>> scratch;
    for (index_t i = begin; i < end; ++i) {
      if (detail::kept_class(options, classes[static_cast<std::size_t>(i)])) continue;
      // The tree returns the `want` nearest with ties at the last distance cut arbitrarily, so
      // ask for more until the (k-1)-th other point lies clearly inside that last distance: then
      // every point up to it, ties included, is among the candidates. The margin covers the
      // tree's rounding of distances, which may differ from smoothing_distance2's in the last bit.
      for (index_t want = options.k + 1;; want *= 2) {
        index.knn(index.point(i), want, found, tree_d2);
        others.clear();
        for (const index_t j : found)
          if (j != i) others.emplace_back(detail::smoothing_distance2(xyz, i, j), j);
        std::sort(others.begin(), others.end());
        const auto needed = static_cast<std::size_t>(options.k - 1);
        const bool everything = static_cast<index_t>(found.size()) < want || want >= n;
        if (everything || (others.size() >= needed && others[needed - 1].first < tree_d2.back() * (1.0f - 1e-5f))) break;
      }
      members.assign(1, i);
      for (std::size_t p = 0; p < others.size() && static_cast<index_t>(members.size()) < options.k; ++p)
        if (options.radius <= 0.0f || others[p].first <= r2) members.push_back(others[p].second);
      detail::vote(i, members, classes, scratch, out);
    }
  });
  for (index_t i = 0; i < n; ++i)
    out.changed += out.classes[static_cast<std::size_t>(i)] != classes[static_cast<std::size_t>(i)] ? 1 : 0;
  return out;
}
#endif  // DVS_BODIES

/// Reference for smooth_labels(): every point's neighbours by a full sort of all distances.
DVS_INLINE SmoothedLabels smooth_labels_ref(std::span<const float> xyz, std::span<const std::int32_t> classes,
                                            const SmoothingOptions& options = {});
#if DVS_BODIES
DVS_INLINE SmoothedLabels smooth_labels_ref(std::span<const float> xyz, std::span<const std::int32_t> classes,
                                            const SmoothingOptions& options) {
  const auto n = static_cast<index_t>(xyz.size() / 3);
  detail::check_smoothing(n, classes.size(), options);
  SmoothedLabels out;
  out.classes.assign(classes.begin(), classes.end());
  out.source.resize(static_cast<std::size_t>(n));
  const float r2 = options.radius * options.radius;
  std::vector<std::pair<float, index_t>> others;
  std::vector<index_t> members;
  std::vector<std::pair<std::int32_t, index_t>> scratch;
  for (index_t i = 0; i < n; ++i) {
    if (detail::kept_class(options, classes[static_cast<std::size_t>(i)])) {
      out.source[static_cast<std::size_t>(i)] = i;
      continue;
    }
    others.clear();
    for (index_t j = 0; j < n; ++j)
      if (j != i) others.emplace_back(detail::smoothing_distance2(xyz, i, j), j);
    std::sort(others.begin(), others.end());
    members.assign(1, i);
    for (const auto& [d2, j] : others) {
      if (static_cast<index_t>(members.size()) >= options.k) break;
      if (options.radius <= 0.0f || d2 <= r2) members.push_back(j);
    }
    detail::vote(i, members, classes, scratch, out);
    out.changed += out.classes[static_cast<std::size_t>(i)] != classes[static_cast<std::size_t>(i)] ? 1 : 0;
  }
  return out;
}
#endif  // DVS_BODIES

}  // namespace dvs
