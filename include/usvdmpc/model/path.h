// The reference path: the paper's straight line, or a chain of straight
// segments and circular arcs from the reference start and heading
// (scenario `reference.path`), continued straight beyond its last piece.
//
// Arc length s is the path parameter; the reference moves along it at the
// reference speed, s(t) = speed dt t. Heading(s) is the tangent's direction
// (not wrapped: it is continuous along the path), Curvature(s) the signed
// curvature (+ turns left, counter-clockwise; zero on straight pieces).
#pragma once

#include <vector>

#include <Eigen/Core>

namespace usvdmpc {

enum class PathPieceType { kStraight, kArc };

struct PathPiece {
  PathPieceType type = PathPieceType::kStraight;
  double length = 0.0;  // straight: its length (L)
  double radius = 0.0;  // arc: its radius (L)
  double angle = 0.0;   // arc: the heading change (rad), + to the left
  double arc_length() const;
};

class ReferencePath {
 public:
  ReferencePath(const Eigen::Vector2d& start, double heading, std::vector<PathPiece> pieces);

  // No pieces: the straight line of the paper.
  bool straight() const { return pieces_.empty(); }
  // Arc length of the pieces (the path goes on straight beyond it).
  double length() const { return starts_.back().s; }

  Eigen::Vector2d Position(double s) const;
  double Heading(double s) const;
  double Curvature(double s) const;

 private:
  struct Start {
    double s = 0.0;
    Eigen::Vector2d position = Eigen::Vector2d::Zero();
    double heading = 0.0;
  };
  // The piece s falls in (pieces_.size() beyond the end, 0 before the start).
  size_t PieceAt(double s) const;

  std::vector<PathPiece> pieces_;
  // starts_[k]: where piece k begins; starts_[pieces_.size()] the end.
  std::vector<Start> starts_;
};

}  // namespace usvdmpc
