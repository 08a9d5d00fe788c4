#include "usvdmpc/model/formation.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "usvdmpc/base/geometry.h"
#include "usvdmpc/base/rng.h"

namespace usvdmpc {

namespace {
constexpr const char* kShapes[] = {"wedge", "line", "column", "grid", "circle"};
}  // namespace

bool IsFormationShape(const std::string& shape) {
  return std::find(std::begin(kShapes), std::end(kShapes), shape) != std::end(kShapes);
}

const char* FormationShapes() { return "wedge, line, column, grid, circle"; }

std::vector<std::array<double, 2>> FormationOffsets(const std::string& shape, int n, double s) {
  if (!IsFormationShape(shape)) throw std::invalid_argument("unknown formation shape " + shape);
  std::vector<std::array<double, 2>> out;
  out.push_back({0.0, 0.0});
  if (shape == "wedge") {
    for (int k = 1; static_cast<int>(out.size()) < n; ++k) {
      for (int j = 0; j <= k && static_cast<int>(out.size()) < n; ++j) {
        out.push_back({-k * s, s * (k - 2 * j)});
      }
    }
  } else if (shape == "line") {
    for (int k = 1; static_cast<int>(out.size()) < n; ++k) {
      out.push_back({0.0, k * s});
      if (static_cast<int>(out.size()) < n) out.push_back({0.0, -k * s});
    }
  } else if (shape == "column") {
    for (int k = 1; k < n; ++k) out.push_back({-k * s, 0.0});
  } else if (shape == "grid") {
    const int columns = std::max(1, static_cast<int>(std::ceil(std::sqrt(n - 1.0))));
    for (int k = 0; k < n - 1; ++k) {
      out.push_back({-(k / columns + 1) * s, (k % columns - 0.5 * (columns - 1)) * s});
    }
  } else {  // circle: chord s between neighbours, the leader at angle 0
    const double radius = n > 1 ? s / (2.0 * std::sin(kPi / n)) : 0.0;
    for (int k = 1; k < n; ++k) {
      const double a = 2.0 * kPi * k / n;
      out.push_back({radius * (std::cos(a) - 1.0), radius * std::sin(a)});
    }
  }
  return out;
}

TopologyConfig NearestAheadTopology(const std::vector<std::array<double, 2>>& offsets,
                                    int senders,
                                    int backups) {
  TopologyConfig t;
  t.edges.clear();
  t.backups.clear();
  const int n = static_cast<int>(offsets.size());
  for (int i = 1; i < n; ++i) {
    std::vector<int> ahead(static_cast<size_t>(i));
    std::iota(ahead.begin(), ahead.end(), 0);
    const auto dist = [&](int j) {
      return std::hypot(offsets[i][0] - offsets[j][0], offsets[i][1] - offsets[j][1]);
    };
    std::stable_sort(ahead.begin(), ahead.end(), [&](int a, int b) { return dist(a) < dist(b); });
    const int k = std::min(senders, i);
    for (int j = 0; j < k; ++j) t.edges.push_back({ahead[j] + 1, i + 1});
    std::vector<int> spare;
    for (int j = k; j < i && static_cast<int>(spare.size()) < backups; ++j) {
      spare.push_back(ahead[j] + 1);
    }
    if (!spare.empty()) t.backups[i + 1] = spare;
  }
  return t;
}

std::vector<std::array<double, 3>> PosesNearSlots(const std::vector<std::array<double, 2>>& offsets,
                                                  const ReferenceConfig& reference,
                                                  double spread,
                                                  double heading_spread,
                                                  uint64_t seed) {
  std::vector<std::array<double, 3>> poses;
  const Eigen::Matrix2d rotation = Rotation2(reference.heading);
  for (size_t i = 0; i < offsets.size(); ++i) {
    const Eigen::Vector2d slot = Eigen::Vector2d(reference.start[0], reference.start[1]) +
                                 rotation * Eigen::Vector2d(offsets[i][0], offsets[i][1]);
    // One stream per vessel: adding vessels leaves the others' poses as they were.
    Rng rng(seed, i, StreamKind::kDraws, 0x1517);
    const double dx = rng.Uniform(-spread, spread), dy = rng.Uniform(-spread, spread);
    const double dpsi = rng.Uniform(-heading_spread, heading_spread);
    poses.push_back({slot.x() + dx, slot.y() + dy, reference.heading + dpsi});
  }
  return poses;
}

}  // namespace usvdmpc
