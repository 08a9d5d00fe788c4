#include "usvdmpc/model/path.h"

#include <cmath>
#include <utility>

namespace usvdmpc {

namespace {

Eigen::Vector2d Direction(double heading) { return {std::cos(heading), std::sin(heading)}; }

// The pose a distance sigma into a piece that begins at (p, heading).
void Advance(const PathPiece& piece, const Eigen::Vector2d& p, double heading, double sigma,
             Eigen::Vector2d* position, double* heading_out) {
  if (piece.type == PathPieceType::kStraight) {
    *position = p + sigma * Direction(heading);
    *heading_out = heading;
    return;
  }
  // Circle of signed curvature kappa: centre at p + R n, n the left normal
  // for a left turn; psi(sigma) = heading + kappa sigma.
  const double kappa = (piece.angle > 0.0 ? 1.0 : -1.0) / piece.radius;
  const double psi = heading + kappa * sigma;
  *position = p + Eigen::Vector2d(std::sin(psi) - std::sin(heading),
                                  std::cos(heading) - std::cos(psi)) /
                      kappa;
  *heading_out = psi;
}

}  // namespace

double PathPiece::arc_length() const {
  return type == PathPieceType::kStraight ? length : radius * std::abs(angle);
}

ReferencePath::ReferencePath(const Eigen::Vector2d& start,
                             double heading,
                             std::vector<PathPiece> pieces)
    : pieces_(std::move(pieces)) {
  Start at;
  at.position = start;
  at.heading = heading;
  starts_.push_back(at);
  for (const PathPiece& piece : pieces_) {
    Start next;
    next.s = at.s + piece.arc_length();
    Advance(piece, at.position, at.heading, piece.arc_length(), &next.position, &next.heading);
    starts_.push_back(next);
    at = next;
  }
}

size_t ReferencePath::PieceAt(double s) const {
  size_t k = 0;
  while (k < pieces_.size() && s >= starts_[k + 1].s) ++k;
  return k;
}

Eigen::Vector2d ReferencePath::Position(double s) const {
  Eigen::Vector2d p;
  double heading;
  const size_t k = PieceAt(s);
  const Start& at = starts_[k];
  if (k == pieces_.size() || s < 0.0) {
    // Straight on beyond the end, and back along the first heading before s = 0.
    return at.position + (s - at.s) * Direction(at.heading);
  }
  Advance(pieces_[k], at.position, at.heading, s - at.s, &p, &heading);
  return p;
}

double ReferencePath::Heading(double s) const {
  const size_t k = PieceAt(s);
  const Start& at = starts_[k];
  if (k == pieces_.size() || s < 0.0) return at.heading;
  Eigen::Vector2d p;
  double heading;
  Advance(pieces_[k], at.position, at.heading, s - at.s, &p, &heading);
  return heading;
}

double ReferencePath::Curvature(double s) const {
  const size_t k = PieceAt(s);
  if (k == pieces_.size() || s < 0.0 || pieces_[k].type == PathPieceType::kStraight) return 0.0;
  return (pieces_[k].angle > 0.0 ? 1.0 : -1.0) / pieces_[k].radius;
}

}  // namespace usvdmpc
