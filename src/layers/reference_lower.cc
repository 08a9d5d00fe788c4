// The lower layer's dense reference solver (reference_solver.h): the RK4
// model of problem P_i with its analytic sensitivities and second-order term,
// on the engine of src/layers/reference_dense.h.
#include <array>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

#include "layers/options_check.h"
#include "layers/reference_dense.h"
#include "usvdmpc/layers/reference_solver.h"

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

using Matrix32d = Eigen::Matrix<double, 3, 2>;

// ---------------------------------------------------------------------------
// Lower layer model.

using Matrix35d = Eigen::Matrix<double, 3, 5>;
using Matrix52d = Eigen::Matrix<double, 5, 2>;
using Matrix5d = Eigen::Matrix<double, 5, 5>;

int Sign(double a) { return (a > 0.0) - (a < 0.0); }

// sum_d rho_d grad^2 n_d(nu), the contracted Hessian of n(nu) =
// C(nu) nu + D(nu) nu. Written out (c13 = c13_r r + c13_v v, see
// CoriolisAndDampingJacobian):
//   n0 = -c13_r r^2 - c13_v v r - X_u u - X_uu |u| u - X_uuu u^3
//   n1 = m_a u r - Y_v v - Y_vv |v| v - Y_rv |r| v
//        - Y_r r - Y_vr |v| r - Y_rr |r| r,                m_a = m - X_udot
//   n2 = (c13_r r + c13_v v) u - m_a u v - N_v v - N_vv |v| v - N_rv |r| v
//        - N_r r - N_vr |v| r - N_rr |r| r
// with d2(|u| u)/du2 = 2 sign(u), d2(|r| v)/dv dr = sign(r) and
// d2(|r| v)/dr2 = 0 away from r = 0 (the kinks, where the Hessian is
// undefined and sign(0) = 0 is used).
Matrix3d ContractedDampingHessian(const VesselModel& v, const Vector3d& rho,
                                  const Vector3d& nu) {
  const double c13_v = v.m - v.Y_vdot;
  const double c13_r = v.m * v.x_g - v.Y_rdot;
  const double m_a = v.m - v.X_udot;
  const int sv = Sign(nu(1)), sr = Sign(nu(2));
  Matrix3d hs;
  hs(0, 0) = rho(0) * (-2.0 * v.X_uu * Sign(nu(0)) - 6.0 * v.X_uuu * nu(0));
  hs(1, 1) = rho(1) * (-2.0 * v.Y_vv * sv) + rho(2) * (-2.0 * v.N_vv * sv);
  hs(2, 2) = -2.0 * rho(0) * c13_r - 2.0 * rho(1) * v.Y_rr * sr - 2.0 * rho(2) * v.N_rr * sr;
  hs(0, 1) = hs(1, 0) = rho(2) * (c13_v - m_a);
  hs(0, 2) = hs(2, 0) = rho(1) * m_a + rho(2) * c13_r;
  hs(1, 2) = hs(2, 1) = -rho(0) * c13_v - rho(1) * (v.Y_rv * sr + v.Y_vr * sv) -
                        rho(2) * (v.N_rv * sr + v.N_vr * sv);
  return hs;
}

// One RK4 step's stages and their derivatives in w = (nu, tau).
struct Rk4Stages {
  std::array<Vector3d, 4> y;    // stage arguments y_1 = nu, y_2, y_3, y_4
  std::array<Matrix3d, 4> f_y;  // df/dy at y_i = -M^-1 dn/dnu(y_i)
  std::array<Matrix35d, 4> dy;  // dy_i/dw
  Matrix35d dphi;               // dnu(k+1)/dw
};

class LowerModel {
 public:
  LowerModel(const VesselModel& model, const LowerLayerOptions& options)
      : model_(internal::ValidatedModel(model, "LowerReferenceSolver")),
        options_(internal::Validated(options)) {
    np_ = options.np;
    nc_ = options.nc;
    nu_.resize(np_ + 1);
    stages_.resize(np_);
    sens_.assign(static_cast<size_t>(np_ + 1) * nc_, Matrix32d::Zero());
    wg_blocks_.resize(nc_);
    dw_const_.setZero();
    dw_const_.rightCols<2>() = model.M_inv * model.B;
    sqrt_q_ = options.Q.cwiseSqrt();
    sqrt_r_ = options.R.cwiseSqrt();
  }

  int Size() const { return 2 * nc_; }
  int Block(int k) const { return std::min(k, nc_ - 1); }
  const VesselModel& model() const { return model_; }
  const LowerLayerOptions& options() const { return options_; }
  const std::vector<Vector3d>& trajectory() const { return nu_; }

  void Bind(const LowerLayerProblem* problem) {
    if (problem->nu_ref.size() < static_cast<size_t>(np_) + 1) {
      throw std::invalid_argument("lower reference solver: nu_ref needs np + 1 entries");
    }
    problem_ = problem;
  }

  double Cost(const VectorXd& x) {
    Rollout(x, false);
    return ResidualCost(x);
  }

  double Linearize(const VectorXd& x, VectorXd* g, MatrixXd* h, MatrixXd* s) {
    Rollout(x, true);
    const double f = ResidualCost(x);
    g->setZero();
    h->setZero();
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      g->segment<2>(2 * b) +=
          2.0 * options_.R.cwiseProduct(x.segment<2>(2 * b) - problem_->tau_eq);
      h->diagonal().segment<2>(2 * b) += 2.0 * options_.R;
    }
    for (int k = 1; k <= np_; ++k) {
      const int last = Block(k - 1);
      const Vector3d qe = options_.Q.cwiseProduct(nu_[k] - problem_->nu_ref[k]);
      for (int i = 0; i <= last; ++i) {
        const Matrix32d& si = Sens(k, i);
        g->segment<2>(2 * i) += 2.0 * si.transpose() * qe;
        const Matrix32d qsi = options_.Q.asDiagonal() * si;
        for (int j = i; j <= last; ++j) {
          h->block<2, 2>(2 * i, 2 * j) += 2.0 * qsi.transpose() * Sens(k, j);
        }
      }
    }
    MirrorUpper(h);
    SecondOrder(s);
    return f;
  }

  void Residuals(const VectorXd& x, VectorXd* r, MatrixXd* jac) {
    const bool with_jac = jac != nullptr;
    Rollout(x, with_jac);
    const int rows = 5 * np_;
    r->resize(rows);
    if (with_jac) jac->setZero(rows, Size());
    for (int k = 1; k <= np_; ++k) {
      const int row = 3 * (k - 1);
      r->segment<3>(row) = sqrt_q_.cwiseProduct(nu_[k] - problem_->nu_ref[k]);
      if (!with_jac) continue;
      for (int j = 0; j <= Block(k - 1); ++j) {
        jac->block<3, 2>(row, 2 * j) = sqrt_q_.asDiagonal() * Sens(k, j);
      }
    }
    for (int k = 0; k < np_; ++k) {
      const int row = 3 * np_ + 2 * k;
      const int b = Block(k);
      r->segment<2>(row) = sqrt_r_.cwiseProduct(x.segment<2>(2 * b) - problem_->tau_eq);
      if (with_jac) jac->block<2, 2>(row, 2 * b) = sqrt_r_.asDiagonal();
    }
  }

 private:
  Matrix32d& Sens(int k, int j) { return sens_[static_cast<size_t>(k) * nc_ + j]; }

  // One classic RK4 step, values from VelocityDerivative (vessel.h) in the
  // order of Rk4VelocityStep. With stages, also the chain rule through the
  // four stages, K_i = dk_i/dw = f_y(y_i) dy_i/dw + [0, M^-1 B]:
  //   dy_1/dw = [I, 0],  dy_2/dw = [I, 0] + h/2 K_1,
  //   dy_3/dw = [I, 0] + h/2 K_2,  dy_4/dw = [I, 0] + h K_3,
  //   dnu(k+1)/dw = [I, 0] + h/6 (K_1 + 2 K_2 + 2 K_3 + K_4).
  Vector3d Step(const Vector3d& nu, const Vector2d& tau, Rk4Stages* st) const {
    const double h = options_.dt_s;
    const Vector3d& tau_d = problem_->tau_d;
    const Vector3d k1 = VelocityDerivative<double>(model_, nu, tau, tau_d);
    const Vector3d y2 = nu + (0.5 * h) * k1;
    const Vector3d k2 = VelocityDerivative<double>(model_, y2, tau, tau_d);
    const Vector3d y3 = nu + (0.5 * h) * k2;
    const Vector3d k3 = VelocityDerivative<double>(model_, y3, tau, tau_d);
    const Vector3d y4 = nu + h * k3;
    const Vector3d k4 = VelocityDerivative<double>(model_, y4, tau, tau_d);
    if (st != nullptr) {
      st->y = {nu, y2, y3, y4};
      Matrix35d base = Matrix35d::Zero();
      base.leftCols<3>().setIdentity();
      const double step[4] = {0.0, 0.5 * h, 0.5 * h, h};
      const double weight[4] = {1.0, 2.0, 2.0, 1.0};
      Matrix35d k_w = Matrix35d::Zero();  // K_{i-1}
      st->dphi = base;
      for (int i = 0; i < 4; ++i) {
        st->f_y[i] = -model_.M_inv * CoriolisAndDampingJacobian(model_, st->y[i]);
        st->dy[i] = base + step[i] * k_w;
        k_w = st->f_y[i] * st->dy[i] + dw_const_;
        st->dphi += (h / 6.0) * weight[i] * k_w;
      }
    }
    return nu + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }

  // W = grad^2_w (mu . nu(k+1)) for one step. By reverse accumulation over
  // the stages, omega_i = d(mu . nu(k+1))/dk_i (total):
  //   omega_4 = h/6 mu,  omega_3 = h/3 mu + h f_y(y_4)^T omega_4,
  //   omega_2 = h/3 mu + h/2 f_y(y_3)^T omega_3,
  //   omega_1 = h/6 mu + h/2 f_y(y_2)^T omega_2,
  // and, since f is affine in tau and tau, nu are the independent variables,
  //   W = sum_i dy_i^T (omega_i . f_yy(y_i)) dy_i,
  //   omega . f_yy(y) = -sum_d (M^-T omega)_d grad^2 n_d(y).
  Matrix5d StepCurvature(const Rk4Stages& st, const Vector3d& mu) const {
    const double h = options_.dt_s;
    const double step[4] = {0.0, 0.5 * h, 0.5 * h, h};
    const double beta[4] = {h / 6.0, h / 3.0, h / 3.0, h / 6.0};
    Matrix5d w = Matrix5d::Zero();
    Vector3d omega = beta[3] * mu;
    for (int i = 3; i >= 0; --i) {
      if (i < 3) omega = beta[i] * mu + step[i + 1] * st.f_y[i + 1].transpose() * omega;
      const Vector3d rho = model_.M_inv.transpose() * omega;
      const Matrix3d hn = ContractedDampingHessian(model_, rho, st.y[i]);
      if (i == 0) {
        w.topLeftCorner<3, 3>() -= hn;  // dy_1/dw = [I, 0]
        continue;
      }
      // Two products (a nested lazy product would redo the inner one per
      // coefficient).
      const Matrix35d hy = hn * st.dy[i];
      w.noalias() -= st.dy[i].transpose() * hy;
    }
    return w;
  }

  // s = sum_k G_k^T W_k G_k with W_k = StepCurvature(step k, mu(k+1)) and
  // G_k = d(nu(k), tau(b(k)))/dx; adjoint mu(Np) = 2 Q e(Np),
  // mu(k) = 2 Q e(k) + (dnu(k+1)/dnu(k))^T mu(k+1), e(k) = nu(k) - nu_ref[k].
  // Needs the stages of a Rollout with sensitivities.
  void SecondOrder(MatrixXd* s) {
    s->setZero();
    Vector3d mu = 2.0 * options_.Q.cwiseProduct(nu_[np_] - problem_->nu_ref[np_]);
    for (int k = np_ - 1; k >= 0; --k) {
      const int b = Block(k);
      const Matrix5d w = StepCurvature(stages_[k], mu);
      // G_k's block column j is [S(k, j); [j = b] I]: its identity rows
      // pick columns of W and rows of W G instead of multiplying by them.
      for (int j = 0; j <= b; ++j) {
        Matrix52d& wg = wg_blocks_[j];
        wg.noalias() = w.leftCols<3>() * Sens(k, j);
        if (j == b) wg += w.rightCols<2>();
      }
      for (int i = 0; i <= b; ++i) {
        for (int j = i; j <= b; ++j) {
          auto block = s->block<2, 2>(2 * i, 2 * j);
          block.noalias() += Sens(k, i).transpose() * wg_blocks_[j].topRows<3>();
          if (i == b) block += wg_blocks_[j].bottomRows<2>();
        }
      }
      if (k >= 1) {
        mu = 2.0 * options_.Q.cwiseProduct(nu_[k] - problem_->nu_ref[k]) +
             stages_[k].dphi.leftCols<3>().transpose() * mu;
      }
    }
    MirrorUpper(s);  // only the upper block triangle was accumulated
  }

  // nu(k+1) = RK4(nu(k), tau(b(k))); S(k+1, j) = dphi/dnu S(k, j) + [j = b(k)]
  // dphi/dtau.
  void Rollout(const VectorXd& x, bool sensitivities) {
    nu_[0] = problem_->nu0;
    if (sensitivities) {
      for (int j = 0; j < nc_; ++j) Sens(0, j).setZero();
    }
    for (int k = 0; k < np_; ++k) {
      const int b = Block(k);
      const Vector2d tau = x.segment<2>(2 * b);
      Rk4Stages* st = sensitivities ? &stages_[k] : nullptr;
      nu_[k + 1] = Step(nu_[k], tau, st);
      if (!sensitivities) continue;
      for (int j = 0; j < nc_; ++j) {
        Matrix32d& next = Sens(k + 1, j);
        if (j > b) {
          next.setZero();
          continue;
        }
        next.noalias() = st->dphi.leftCols<3>() * Sens(k, j);
        if (j == b) next += st->dphi.rightCols<2>();
      }
    }
  }

  double ResidualCost(const VectorXd& x) const {
    double f = 0.0;
    for (int k = 1; k <= np_; ++k) {
      const Vector3d e = nu_[k] - problem_->nu_ref[k];
      f += e.dot(options_.Q.cwiseProduct(e));
    }
    for (int k = 0; k < np_; ++k) {
      const Vector2d e = x.segment<2>(2 * Block(k)) - problem_->tau_eq;
      f += e.dot(options_.R.cwiseProduct(e));
    }
    return f;
  }

  VesselModel model_;
  LowerLayerOptions options_;
  int np_ = 0;
  int nc_ = 0;
  const LowerLayerProblem* problem_ = nullptr;
  Matrix35d dw_const_;  // df/dw at fixed y: [0, M^-1 B]
  std::vector<Vector3d> nu_;
  std::vector<Rk4Stages> stages_;
  std::vector<Matrix32d> sens_;  // (np + 1) x nc blocks dnu(k)/dtau(j)
  std::vector<Matrix52d> wg_blocks_;  // W_k G_k, block column j
  Vector3d sqrt_q_;
  Vector2d sqrt_r_;
};

void LowerBounds(const LowerLayerOptions& o, VectorXd* lo, VectorXd* hi) {
  lo->resize(2 * o.nc);
  hi->resize(2 * o.nc);
  for (int j = 0; j < o.nc; ++j) {
    lo->segment<2>(2 * j) = o.input_min;
    hi->segment<2>(2 * j) = o.input_max;
  }
}

VectorXd PackLower(const std::vector<Vector2d>& inputs, int nc, const Vector2d& fallback) {
  VectorXd x(2 * nc);
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    x.segment<2>(2 * j) = idx < inputs.size()   ? inputs[idx]
                          : inputs.empty()      ? fallback
                                                : inputs.back();
  }
  return x;
}
}  // namespace

// ---------------------------------------------------------------------------
// dn/dnu, differentiating CoriolisAndDamping (vessel.h) term by term:
//   c13 = m (x_g r + v) - (Y_vdot v + Y_rdot r),  c23 = (m - X_udot) u
//   n0 = -c13 r + d11 u,  d11 = -X_u - X_uu |u| - X_uuu u^2
//   n1 = c23 r + d22 v + d23 r,  d22 = -Y_v - Y_vv |v| - Y_rv |r|,
//                                d23 = -Y_r - Y_vr |v| - Y_rr |r|
//   n2 = c13 u - c23 v + d32 v + d33 r,  d32 = -N_v - N_vv |v| - N_rv |r|,
//                                        d33 = -N_r - N_vr |v| - N_rr |r|
// with d|x|/dx = sign(x) (0 at the kink).
Eigen::Matrix3d CoriolisAndDampingJacobian(const VesselModel& v, const Eigen::Vector3d& nu) {
  const double u = nu(0), sway = nu(1), r = nu(2);
  const double abs_v = std::abs(sway), abs_r = std::abs(r);
  const int sv = Sign(sway), sr = Sign(r);
  const double c13 = v.m * (v.x_g * r + sway) - (v.Y_vdot * sway + v.Y_rdot * r);
  const double c13_v = v.m - v.Y_vdot;        // dc13/dv
  const double c13_r = v.m * v.x_g - v.Y_rdot;  // dc13/dr
  const double mu_a = v.m - v.X_udot;           // dc23/du
  const double c23 = mu_a * u;
  const double d22 = -v.Y_v - v.Y_vv * abs_v - v.Y_rv * abs_r;
  const double d23 = -v.Y_r - v.Y_vr * abs_v - v.Y_rr * abs_r;
  const double d32 = -v.N_v - v.N_vv * abs_v - v.N_rv * abs_r;
  const double d33 = -v.N_r - v.N_vr * abs_v - v.N_rr * abs_r;
  Eigen::Matrix3d j;
  // d(d11 u)/du = -X_u - 2 X_uu |u| - 3 X_uuu u^2.
  j(0, 0) = -v.X_u - 2.0 * v.X_uu * std::abs(u) - 3.0 * v.X_uuu * u * u;
  j(0, 1) = -c13_v * r;
  j(0, 2) = -c13_r * r - c13;
  j(1, 0) = mu_a * r;
  // d(d22 v + d23 r)/dv = d22 + (dd22/dv) v + (dd23/dv) r
  //                     = d22 - Y_vv |v| - Y_vr sign(v) r.
  j(1, 1) = d22 - v.Y_vv * abs_v - v.Y_vr * sv * r;
  // d(c23 r + d22 v + d23 r)/dr = c23 + (dd22/dr) v + d23 + (dd23/dr) r
  //                             = c23 - Y_rv sign(r) v + d23 - Y_rr |r|.
  j(1, 2) = c23 - v.Y_rv * sr * sway + d23 - v.Y_rr * abs_r;
  j(2, 0) = c13 - mu_a * sway;
  // d(c13 u - c23 v + d32 v + d33 r)/dv
  //   = c13_v u - c23 + d32 - N_vv |v| - N_vr sign(v) r.
  j(2, 1) = c13_v * u - c23 + d32 - v.N_vv * abs_v - v.N_vr * sv * r;
  // d(c13 u + d32 v + d33 r)/dr = c13_r u - N_rv sign(r) v + d33 - N_rr |r|.
  j(2, 2) = c13_r * u - v.N_rv * sr * sway + d33 - v.N_rr * abs_r;
  return j;
}

// ---------------------------------------------------------------------------
// Lower layer API.

void LowerReferenceResiduals(const VesselModel& model, const LowerLayerOptions& options,
                             const LowerLayerProblem& problem,
                             const std::vector<Eigen::Vector2d>& inputs,
                             Eigen::VectorXd* residuals, Eigen::MatrixXd* jacobian) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  lower.Residuals(PackLower(inputs, options.nc, problem.tau_eq), residuals, jacobian);
}

double LowerReferenceCost(const VesselModel& model, const LowerLayerOptions& options,
                          const LowerLayerProblem& problem,
                          const std::vector<Eigen::Vector2d>& inputs) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  return lower.Cost(PackLower(inputs, options.nc, problem.tau_eq));
}

Eigen::VectorXd LowerGradient(const VesselModel& model, const LowerLayerOptions& options,
                              const LowerLayerProblem& problem,
                              const std::vector<Eigen::Vector2d>& inputs) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  const int n = lower.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  lower.Linearize(PackLower(inputs, options.nc, problem.tau_eq), &g, &h, &s);
  return g;
}

Eigen::MatrixXd LowerHessian(const VesselModel& model, const LowerLayerOptions& options,
                             const LowerLayerProblem& problem,
                             const std::vector<Eigen::Vector2d>& inputs) {
  LowerModel lower(model, options);
  lower.Bind(&problem);
  const int n = lower.Size();
  VectorXd g(n);
  MatrixXd h(n, n), s(n, n);
  lower.Linearize(PackLower(inputs, options.nc, problem.tau_eq), &g, &h, &s);
  return h + s;
}

Eigen::VectorXd LowerProjectedGradient(const VesselModel& model,
                                       const LowerLayerOptions& options,
                                       const LowerLayerProblem& problem,
                                       const std::vector<Eigen::Vector2d>& inputs,
                                       double bound_tolerance) {
  VectorXd lo, hi;
  LowerBounds(options, &lo, &hi);
  return ProjectGradient(PackLower(inputs, options.nc, problem.tau_eq),
                         LowerGradient(model, options, problem, inputs), lo, hi,
                         bound_tolerance);
}

struct LowerReferenceSolver::Impl {
  Impl(const VesselModel& vessel, const LowerLayerOptions& options,
       const ReferenceSolverSettings& s)
      : model(vessel, options), settings(s), ws(model.Size()) {
    LowerBounds(options, &lo, &hi);
  }
  LowerModel model;
  ReferenceSolverSettings settings;
  BoxWorkspace ws;
  VectorXd lo, hi;
};

LowerReferenceSolver::LowerReferenceSolver(const VesselModel& model,
                                           const LowerLayerOptions& options,
                                           const ReferenceSolverSettings& settings)
    : impl_(nullptr) {
  internal::Validated(options);
  // The hand-derived sensitivities follow one RK4 step per lower period.
  if (options.prediction_substeps != 1) {
    throw std::invalid_argument("LowerLayerOptions.prediction_substeps = " +
                                std::to_string(options.prediction_substeps) +
                                ": must be 1 for LowerReferenceSolver (it predicts one RK4 "
                                "step per lower period)");
  }
  impl_ = std::make_unique<Impl>(model, options, internal::Validated(settings));
}
LowerReferenceSolver::~LowerReferenceSolver() = default;
LowerReferenceSolver::LowerReferenceSolver(LowerReferenceSolver&&) noexcept = default;
LowerReferenceSolver& LowerReferenceSolver::operator=(LowerReferenceSolver&&) noexcept =
    default;

const LowerLayerOptions& LowerReferenceSolver::options() const {
  return impl_->model.options();
}
const VesselModel& LowerReferenceSolver::model() const { return impl_->model.model(); }

void LowerReferenceSolver::Solve(const LowerLayerProblem& problem,
                                 LowerLayerSolution* solution) {
  const auto start = std::chrono::steady_clock::now();
  Impl& s = *impl_;
  const int nc = s.model.options().nc;
  s.model.Bind(&problem);
  for (int j = 0; j < nc; ++j) {
    const size_t idx = static_cast<size_t>(j);
    s.ws.x.segment<2>(2 * j) = idx < problem.warm_start.size() ? problem.warm_start[idx]
                               : problem.warm_start.empty()    ? problem.tau_eq
                                                               : problem.warm_start.back();
  }
  const BoxResult result = MinimizeBox(&s.model, s.lo, s.hi, s.settings, &s.ws);
  const double cost = s.model.Cost(s.ws.x);
  solution->inputs.resize(nc);
  for (int j = 0; j < nc; ++j) solution->inputs[j] = s.ws.x.segment<2>(2 * j);
  solution->trajectory.assign(s.model.trajectory().begin(), s.model.trajectory().end());
  solution->status = result.status;
  solution->iterations = result.iterations;
  solution->cost = cost;
  solution->solve_us = MicrosecondsSince(start);
}

}  // namespace usvdmpc
