// Small frame and angle helpers shared by every layer (SPEC §3).
#pragma once

#include <cmath>

#include <Eigen/Core>

namespace usvdmpc {

constexpr double kPi = 3.14159265358979323846;

// Wraps an angle to (-pi, pi].
inline double WrapAngle(double a) {
  a = std::fmod(a + kPi, 2.0 * kPi);
  if (a <= 0.0) a += 2.0 * kPi;
  return a - kPi;
}

// R(psi) restricted to the plane: body -> world.
inline Eigen::Matrix2d Rotation2(double psi) {
  const double c = std::cos(psi), s = std::sin(psi);
  Eigen::Matrix2d r;
  r << c, -s, s, c;
  return r;
}

inline Eigen::Vector2d UnitVector(double direction_rad) {
  return {std::cos(direction_rad), std::sin(direction_rad)};
}

}  // namespace usvdmpc
