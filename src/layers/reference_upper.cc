// The upper layer's dense reference solver (reference_solver.h): the model
// of problem F_i with its analytic sensitivities and second-order term, on
// the engine of src/layers/reference_dense.h.
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "layers/options_check.h"
#include "layers/reference_dense.h"
#include "usvdmpc/base/geometry.h"
#include "usvdmpc/layers/reference_solver.h"
#include "usvdmpc/model/kinematics.h"

namespace usvdmpc {

using internal::dense::BoxResult;
using internal::dense::BoxWorkspace;
using internal::dense::Matrix3d;
using internal::dense::MatrixXd;
using internal::dense::MicrosecondsSince;
using internal::dense::MinimizeBox;
using internal::dense::MirrorUpper;
using internal::dense::ProjectGradient;
using internal::dense::Vector2d;
using internal::dense::Vector3d;
using internal::dense::VectorXd;

namespace {

// z - target with the heading component wrapped to (-pi, pi]; the wrap is
// piecewise a constant shift, so d/dz of the difference is the identity.
Vector3d PoseDifference(const Vector3d& z, const Vector3d& target) {
  Vector3d e = z - target;
  e(2) = WrapAngle(e(2));
  return e;
}
// ---------------------------------------------------------------------------
// Upper layer model.

class UpperModel {
 public:
  explicit UpperModel(const UpperLayerOptions& options)
      : options_(internal::Validated(options)) {
    np_ = options.np;
    nc_ = options.nc;
    z_.resize(np_ + 1);
    cos_.resize(np_);
    sin_.resize(np_);
    sens_.assign(static_cast<size_t>(np_ + 1) * nc_, Matrix3d::Zero());
    lambda_.resize(np_ + 1);
    wsum_.resize(np_ + 1);
    sqrt_r_ = options.R.cwiseSqrt();
    sqrt_q_ = options.Q.cwiseSqrt();
    sqrt_f_ = options.F.cwiseSqrt();
    sqrt_g_ = options.G.cwiseSqrt();
    sqrt_t_ = options.terminal.cwiseSqrt();
  }

  int Size() const { return 3 * nc_; }
  int Block(int k) const { return std::min(k, nc_ - 1); }
  const UpperLayerOptions& options() const { return options_; }
  const std::vector<Vector3d>& trajectory() const { return z_; }

  void Bind(const UpperLayerProblem* problem) {
    const size_t need = static_cast<size_t>(np_) + 1;
    if (problem->z_des.size() < need) {
      throw std::invalid_argument("upper reference solver: z_des needs np + 1 entries");
    }
    if (problem->use_assumed && problem->z_assumed.size() < need) {
      throw std::invalid_argument("upper reference solver: z_assumed needs np + 1 entries");
    }
    for (const UpperNeighbour& nb : problem->neighbours) {
      if (nb.trajectory.size() < need) {
        throw std::invalid_argument(
            "upper reference solver: neighbour trajectory needs np + 1 entries");
      }
    }
    problem_ = problem;
  }

  double Cost(const VectorXd& x) {
    Rollout(x, false);
    return StateAndInputCost(x);
  }

  double Linearize(const VectorXd& x, VectorXd* g, MatrixXd* h, MatrixXd* s) {
    Rollout(x, true);
    const double f = StateAndInputCost(x);
    g->setZero();
    h->setZero();
    SecondOrder(x, s);
    // Input residuals sqrt(R)(u(b(k)) - v_des): gradient 2 R (u - v_des),
    // Gauss-Newton block 2 R on the diagonal, once per k mapped to b(k).
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      g->segment<3>(3 * b) +=
          2.0 * options_.R.cwiseProduct(x.segment<3>(3 * b) - problem_->v_des);
      h->diagonal().segment<3>(3 * b) += 2.0 * options_.R;
    }
    // State residuals at k = 1..Np depend on u(0..b(k-1)).
    for (int k = 1; k <= np_; ++k) {
      const int last = Block(k - 1);
      for (int i = 0; i <= last; ++i) {
        const Matrix3d& pi = Sens(k, i);
        g->segment<3>(3 * i) += 2.0 * pi.transpose() * lambda_[k];
        const Matrix3d wpi = wsum_[k].asDiagonal() * pi;
        for (int j = i; j <= last; ++j) {
          h->block<3, 3>(3 * i, 3 * j) += 2.0 * wpi.transpose() * Sens(k, j);
        }
      }
    }
    // Rate residuals sqrt(W_D)(u(j) - u(j-1)), u(-1) = u_prev: gradient
    // 2 W_D d_j on j and -2 W_D d_j on j - 1; blocks +2 W_D on both
    // diagonals, -2 W_D between them (the upper triangle; mirrored below).
    if (options_.has_rate_term()) {
      for (int j = 0; j < nc_; ++j) {
        const Vector3d d = x.segment<3>(3 * j) - (j == 0 ? problem_->u_prev : Vector3d(x.segment<3>(3 * (j - 1))));
        g->segment<3>(3 * j) += 2.0 * options_.rate.cwiseProduct(d);
        h->diagonal().segment<3>(3 * j) += 2.0 * options_.rate;
        if (j == 0) continue;
        g->segment<3>(3 * (j - 1)) -= 2.0 * options_.rate.cwiseProduct(d);
        h->diagonal().segment<3>(3 * (j - 1)) += 2.0 * options_.rate;
        for (int a = 0; a < 3; ++a) (*h)(3 * (j - 1) + a, 3 * j + a) -= 2.0 * options_.rate[a];
      }
    }
    MirrorUpper(h);
    return f;
  }

  // Stacked residuals and Jacobian in the layout of reference_solver.h.
  void Residuals(const VectorXd& x, VectorXd* r, MatrixXd* jac) {
    const bool with_jac = jac != nullptr;
    Rollout(x, with_jac);
    const int nn = static_cast<int>(problem_->neighbours.size());
    const int rows = 3 * (np_ + np_ * (1 + (problem_->use_assumed ? 1 : 0) + nn) + 1) +
                     (options_.has_rate_term() ? 3 * nc_ : 0);
    r->resize(rows);
    if (with_jac) jac->setZero(rows, Size());
    int row = 0;
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      r->segment<3>(row) = sqrt_r_.cwiseProduct(x.segment<3>(3 * b) - problem_->v_des);
      if (with_jac) jac->block<3, 3>(row, 3 * b) = sqrt_r_.asDiagonal();
      row += 3;
    }
    // One state block: sqrt(W) (z(k) - target) and its row block.
    auto state_block = [&](int k, const Vector3d& sqrt_w, const Vector3d& target) {
      r->segment<3>(row) = sqrt_w.cwiseProduct(PoseDifference(z_[k], target));
      if (with_jac) {
        for (int j = 0; j <= Block(k - 1); ++j) {
          jac->block<3, 3>(row, 3 * j) = sqrt_w.asDiagonal() * Sens(k, j);
        }
      }
      row += 3;
    };
    for (int k = 1; k <= np_; ++k) {
      state_block(k, sqrt_q_, problem_->z_des[k]);
      if (problem_->use_assumed) state_block(k, sqrt_f_, problem_->z_assumed[k]);
      for (const UpperNeighbour& nb : problem_->neighbours) {
        state_block(k, sqrt_g_, NeighbourTarget(nb, k));
      }
    }
    state_block(np_, sqrt_t_, problem_->z_des[np_]);
    if (options_.has_rate_term()) {
      const Vector3d sqrt_d = options_.rate.cwiseSqrt();
      for (int j = 0; j < nc_; ++j) {
        const Vector3d prev = j == 0 ? problem_->u_prev : Vector3d(x.segment<3>(3 * (j - 1)));
        r->segment<3>(row) = sqrt_d.cwiseProduct(x.segment<3>(3 * j) - prev);
        if (with_jac) {
          jac->block<3, 3>(row, 3 * j) = sqrt_d.asDiagonal();
          if (j > 0) jac->block<3, 3>(row, 3 * (j - 1)) = -sqrt_d.asDiagonal().toDenseMatrix();
        }
        row += 3;
      }
    }
  }

  double TerminalResidual() const {
    return sqrt_t_.cwiseProduct(PoseDifference(z_[np_], problem_->z_des[np_])).norm();
  }

 private:
  Matrix3d& Sens(int k, int j) { return sens_[static_cast<size_t>(k) * nc_ + j]; }

  static Vector3d NeighbourTarget(const UpperNeighbour& nb, int k) {
    Vector3d t = nb.trajectory[k];
    t.head<2>() += nb.offset_difference;
    return t;
  }

  // s = sum_k mu(k+1) . d^2 phi_k, the second-order term of the Hessian by
  // the discrete adjoint of the state recursion (valid for any chain of maps
  // z(k+1) = phi_k(z(k), u(b(k)))):
  //   mu(Np) = 2 lambda(Np),  mu(k) = 2 lambda(k) + A_k^T mu(k+1),
  // with A_k = I + a_k e_3^T, and step k contributes G_k^T W_k G_k, W_k the
  // Hessian of mu(k+1) . phi_k in (z(k), u) and G_k = d(z(k), u(b(k)))/dx.
  // phi depends nonlinearly only on (psi, u, v): with c, s of psi(k),
  //   d2/dpsi2   mu.phi = T [mu_x (-c u + s v) + mu_y (-s u - c v)]
  //   d2/dpsi du mu.phi = T (-mu_x s + mu_y c)
  //   d2/dpsi dv mu.phi = T (-mu_x c - mu_y s)
  // and dpsi(k)/dx is nonzero only at the yaw-rate inputs. Step 0 adds
  // nothing (z(0) is fixed, W_uu = 0); frozen heading is affine: s = 0.
  void SecondOrder(const VectorXd& x, MatrixXd* s) {
    s->setZero();
    if (options_.frozen_heading) return;
    const double t = options_.dt_s;
    Vector3d mu = 2.0 * lambda_[np_];
    for (int k = np_ - 1; k >= 1; --k) {
      const int b = Block(k);
      const double c = cos_[k], sn = sin_[k];
      const double u = x(3 * b), v = x(3 * b + 1);
      const double w_pp = t * (mu(0) * (-c * u + sn * v) + mu(1) * (-sn * u - c * v));
      const double w_pu = t * (-mu(0) * sn + mu(1) * c);
      const double w_pv = t * (-mu(0) * c - mu(1) * sn);
      // dpsi(k)/dr(j) = Sens(k, j)(2, 2), for j <= b(k - 1).
      const int last = Block(k - 1);
      for (int i = 0; i <= last; ++i) {
        const double qi = Sens(k, i)(2, 2);
        if (qi == 0.0) continue;
        for (int j = 0; j <= last; ++j) {
          (*s)(3 * i + 2, 3 * j + 2) += w_pp * qi * Sens(k, j)(2, 2);
        }
        (*s)(3 * i + 2, 3 * b) += w_pu * qi;
        (*s)(3 * b, 3 * i + 2) += w_pu * qi;
        (*s)(3 * i + 2, 3 * b + 1) += w_pv * qi;
        (*s)(3 * b + 1, 3 * i + 2) += w_pv * qi;
      }
      // mu(k) = 2 lambda(k) + mu(k+1) + e_3 (a_k . mu(k+1)).
      const double a0 = t * (-sn * u - c * v), a1 = t * (c * u - sn * v);
      const double feed = a0 * mu(0) + a1 * mu(1);
      mu += 2.0 * lambda_[k];
      mu(2) += feed;
    }
  }

  // z(k+1) = z(k) + T R(psi_rot(k)) u(b(k)) + (d_hat, 0), psi_rot(k) = psi(k)
  // (nonlinear) or psi(0) (frozen heading). With a = d(R u)/dpsi =
  // (-s u - c v, c u - s v, 0) the state transition is dz(k+1)/dz(k) =
  // I + T a e_3^T (identity when frozen) and dz(k+1)/du(b(k)) = T R(psi_rot).
  void Rollout(const VectorXd& x, bool sensitivities) {
    const double t = options_.dt_s;
    z_[0] = problem_->z0;
    if (sensitivities) {
      for (int j = 0; j < nc_; ++j) Sens(0, j).setZero();
    }
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      const Vector3d u = x.segment<3>(3 * b);
      const double psi = options_.frozen_heading ? problem_->z0(2) : z_[k](2);
      const double c = std::cos(psi), s = std::sin(psi);
      cos_[k] = c;
      sin_[k] = s;
      z_[k + 1] = z_[k];
      KinematicStep(c, s, u(0), u(1), u(2), t, problem_->d_hat, &z_[k + 1](0), &z_[k + 1](1),
                    &z_[k + 1](2));
      if (!sensitivities) continue;
      const double a0 = options_.frozen_heading ? 0.0 : t * (-s * u(0) - c * u(1));
      const double a1 = options_.frozen_heading ? 0.0 : t * (c * u(0) - s * u(1));
      for (int j = 0; j < nc_; ++j) {
        Matrix3d& next = Sens(k + 1, j);
        if (j > b) {
          next.setZero();
          continue;
        }
        next = Sens(k, j);
        next.row(0) += a0 * next.row(2);
        next.row(1) += a1 * next.row(2);
        if (j == b) {
          next(0, 0) += t * c;
          next(0, 1) -= t * s;
          next(1, 0) += t * s;
          next(1, 1) += t * c;
          next(2, 2) += t;
        }
      }
    }
  }

  // f over the current rollout; fills lambda_k and wsum_k.
  double StateAndInputCost(const VectorXd& x) {
    double f = 0.0;
    for (int k = 0; k < np_; ++k) {
      const Vector3d e = x.segment<3>(3 * Block(k)) - problem_->v_des;
      f += e.dot(options_.R.cwiseProduct(e));
    }
    if (options_.has_rate_term()) {
      for (int j = 0; j < nc_; ++j) {
        const Vector3d d = x.segment<3>(3 * j) - (j == 0 ? problem_->u_prev : Vector3d(x.segment<3>(3 * (j - 1))));
        f += d.dot(options_.rate.cwiseProduct(d));
      }
    }
    for (int k = 1; k <= np_; ++k) {
      Vector3d& lam = lambda_[k];
      Vector3d& w = wsum_[k];
      lam.setZero();
      w.setZero();
      auto add = [&](const Vector3d& weight, const Vector3d& target) {
        const Vector3d e = PoseDifference(z_[k], target);
        const Vector3d we = weight.cwiseProduct(e);
        f += we.dot(e);
        lam += we;
        w += weight;
      };
      add(options_.Q, problem_->z_des[k]);
      if (problem_->use_assumed) add(options_.F, problem_->z_assumed[k]);
      for (const UpperNeighbour& nb : problem_->neighbours) {
        add(options_.G, NeighbourTarget(nb, k));
      }
      if (k == np_) add(options_.terminal, problem_->z_des[k]);
    }
    return f;
  }

  UpperLayerOptions options_;
  int np_ = 0;
  int nc_ = 0;
  const UpperLayerProblem* problem_ = nullptr;
  std::vector<Vector3d> z_;
  std::vector<double> cos_, sin_;  // of the rotation heading at each step
  std::vector<Matrix3d> sens_;     // (np + 1) x nc blocks dz(k)/du(j)
  std::vector<Vector3d> lambda_;
  std::vector<Vector3d> wsum_;
  Vector3d sqrt_r_, sqrt_q_, sqrt_f_, sqrt_g_, sqrt_t_;
};

void UpperBounds(const UpperLayerOptions& o, VectorXd* lo, VectorXd* hi) {
  lo->resize(3 * o.nc);
  hi->resize(3 * o.nc);
  for (int j = 0; j < o.nc; ++j) {
    lo->segment<3>(3 * j) = o.input_min;
    hi->segment<3>(3 * j) = o.input_max;
  }
}

VectorXd PackUpper(const std::vector<Vector3d>& inputs, int nc, const Vector3d& fallback) {
  VectorXd x(3 * nc);
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    x.segment<3>(3 * j) = idx < inputs.size()   ? inputs[idx]
                          : inputs.empty()      ? fallback
                                                : inputs.back();
  }
  return x;
}

}  // namespace

// ---------------------------------------------------------------------------
// Upper layer API.

void UpperReferenceResiduals(const UpperLayerOptions& options,
                             const UpperLayerProblem& problem,
                             const std::vector<Eigen::Vector3d>& inputs,
                             Eigen::VectorXd* residuals, Eigen::MatrixXd* jacobian) {
  UpperModel model(options);
  model.Bind(&problem);
  model.Residuals(PackUpper(inputs, options.nc, problem.v_des), residuals, jacobian);
}

double UpperReferenceCost(const UpperLayerOptions& options, const UpperLayerProblem& problem,
                          const std::vector<Eigen::Vector3d>& inputs) {
  UpperModel model(options);
  model.Bind(&problem);
  return model.Cost(PackUpper(inputs, options.nc, problem.v_des));
}

Eigen::VectorXd UpperGradient(const UpperLayerOptions& options,
                              const UpperLayerProblem& problem,
                              const std::vector<Eigen::Vector3d>& inputs) {
  UpperModel model(options);
  model.Bind(&problem);
  const int n = model.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  model.Linearize(PackUpper(inputs, options.nc, problem.v_des), &g, &h, &s);
  return g;
}

Eigen::MatrixXd UpperHessian(const UpperLayerOptions& options,
                             const UpperLayerProblem& problem,
                             const std::vector<Eigen::Vector3d>& inputs) {
  UpperModel model(options);
  model.Bind(&problem);
  const int n = model.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  model.Linearize(PackUpper(inputs, options.nc, problem.v_des), &g, &h, &s);
  return h + s;
}

Eigen::VectorXd UpperProjectedGradient(const UpperLayerOptions& options,
                                       const UpperLayerProblem& problem,
                                       const std::vector<Eigen::Vector3d>& inputs,
                                       double bound_tolerance) {
  VectorXd lo, hi;
  UpperBounds(options, &lo, &hi);
  return ProjectGradient(PackUpper(inputs, options.nc, problem.v_des),
                         UpperGradient(options, problem, inputs), lo, hi, bound_tolerance);
}

struct UpperReferenceSolver::Impl {
  Impl(const UpperLayerOptions& options, const ReferenceSolverSettings& s)
      : model(options), settings(s), ws(model.Size()) {
    UpperBounds(options, &lo, &hi);
  }
  UpperModel model;
  ReferenceSolverSettings settings;
  BoxWorkspace ws;
  VectorXd lo, hi;
};

UpperReferenceSolver::UpperReferenceSolver(const UpperLayerOptions& options,
                                           const ReferenceSolverSettings& settings)
    : impl_(std::make_unique<Impl>(options, internal::Validated(settings))) {}
UpperReferenceSolver::~UpperReferenceSolver() = default;
UpperReferenceSolver::UpperReferenceSolver(UpperReferenceSolver&&) noexcept = default;
UpperReferenceSolver& UpperReferenceSolver::operator=(UpperReferenceSolver&&) noexcept =
    default;

const UpperLayerOptions& UpperReferenceSolver::options() const {
  return impl_->model.options();
}

void UpperReferenceSolver::Solve(const UpperLayerProblem& problem,
                                 UpperLayerSolution* solution) {
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  const int nc = s.model.options().nc;
  s.model.Bind(&problem);
  // Warm start, written in place (PackUpper would allocate).
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    s.ws.x.segment<3>(3 * j) = idx < problem.warm_start.size() ? problem.warm_start[idx]
                               : problem.warm_start.empty()    ? problem.v_des
                                                               : problem.warm_start.back();
  }
  const BoxResult result = MinimizeBox(&s.model, s.lo, s.hi, s.settings, &s.ws);
  // The trajectory and terminal residual of the final iterate.
  const double cost = s.model.Cost(s.ws.x);
  solution->inputs.resize(nc);
  for (int j = 0; j < nc; ++j) solution->inputs[j] = s.ws.x.segment<3>(3 * j);
  solution->trajectory.assign(s.model.trajectory().begin(), s.model.trajectory().end());
  solution->status = result.status;
  solution->iterations = result.iterations;
  solution->cost = cost;
  solution->terminal_residual = s.model.TerminalResidual();
  solution->solve_us = MicrosecondsSince(start);
}

}  // namespace usvdmpc
