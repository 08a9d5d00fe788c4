#include "usvdmpc/layers/lower_layer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include "layers/layer_common.h"
#include "layers/lower_residuals.h"
#include "layers/options_check.h"
#include "usvdmpc/layers/reference_solver.h"

namespace usvdmpc {

using internal::ScalarPart;

// The decision vector is 2 N_c values, held in BoxedProblem's 64-bit masks.
static_assert(2 * kMaxControlHorizon <= internal::BoxedProblem::kMaxVariables,
              "kMaxControlHorizon: 2 N_c lower-layer inputs must fit BoxedProblem's masks");

namespace {

// Residuals of the Ceres problem P_i.
int LowerResidualCount(int np, int nc) { return 3 * np + 2 * nc; }

// The vessel's velocity dynamics (vessel.h) flattened into monomials of
// nu = (u, v, r), for the prediction inside the autodiff functor:
//
//   nu_dot = M^-1 (B tau + tau_d - n(nu))
//          = sum_t W(:,t) m_t(nu) + G tau + c,    G = M^-1 B, c = M^-1 tau_d,
//   m(nu)  = (u, v, r, v r, r^2, |u| u, u^3, u r, |v| v, u v, |r| r,
//             |r| v, |v| r),
//
// with W = -M^-1 N and N the coefficients of n(nu) = C(nu) nu + D(nu) nu
// (CoriolisAndDamping, with a1 = m - Y_vdot, a2 = m x_g - Y_rdot,
// a3 = m - X_udot):
//   n_u = -X_u u - a1 v r - a2 r^2 - X_uu |u| u - X_uuu u^3
//   n_v = -Y_v v - Y_r r + a3 u r - Y_vv |v| v - Y_rr |r| r
//         - Y_rv |r| v - Y_vr |v| r
//   n_r = -N_v v - N_r r + a2 u r + (a1 - a3) u v - N_vv |v| v - N_rr |r| r
//         - N_rv |r| v - N_vr |v| r
// Only nonzero weights are kept, and G tau + c is formed once per RK4 step
// (tau is held over it). The paper vessel keeps two monomials (v r, u r) and
// three input weights: a derivative of Jets costs 2 products and 5 axpys
// instead of the ~60 Jet operations of the general form. The same sums in
// another order: equal to VelocityDerivative up to rounding.
struct FlatDynamics {
  static constexpr int kMonomials = 13;
  struct Term {
    int row;
    int monomial;
    double weight;
  };
  std::vector<int> monomials;  // the monomials some term uses, ascending
  std::vector<Term> terms;
  struct InputTerm {
    int row;
    int input;
    double weight;
  };
  std::vector<InputTerm> input_terms;  // nonzero entries of G
  Eigen::Matrix3d M_inv = Eigen::Matrix3d::Zero();

  explicit FlatDynamics(const VesselModel& v) : M_inv(v.M_inv) {
    const double a1 = v.m - v.Y_vdot, a2 = v.m * v.x_g - v.Y_rdot, a3 = v.m - v.X_udot;
    Eigen::Matrix<double, 3, kMonomials> N = Eigen::Matrix<double, 3, kMonomials>::Zero();
    N(0, 0) = -v.X_u;
    N(0, 3) = -a1;
    N(0, 4) = -a2;
    N(0, 5) = -v.X_uu;
    N(0, 6) = -v.X_uuu;
    N(1, 1) = -v.Y_v;
    N(1, 2) = -v.Y_r;
    N(1, 7) = a3;
    N(1, 8) = -v.Y_vv;
    N(1, 10) = -v.Y_rr;
    N(1, 11) = -v.Y_rv;
    N(1, 12) = -v.Y_vr;
    N(2, 1) = -v.N_v;
    N(2, 2) = -v.N_r;
    N(2, 7) = a2;
    N(2, 8) = -v.N_vv;
    N(2, 9) = a1 - a3;
    N(2, 10) = -v.N_rr;
    N(2, 11) = -v.N_rv;
    N(2, 12) = -v.N_vr;
    const Eigen::Matrix<double, 3, kMonomials> W = -v.M_inv * N;
    for (int t = 0; t < kMonomials; ++t) {
      bool used = false;
      for (int i = 0; i < 3; ++i) {
        if (W(i, t) != 0.0) {
          terms.push_back({i, t, W(i, t)});
          used = true;
        }
      }
      if (used) monomials.push_back(t);
    }
    const Eigen::Matrix<double, 3, 2> G = v.M_inv * v.B;
    for (int i = 0; i < 3; ++i) {
      for (int a = 0; a < 2; ++a) {
        if (G(i, a) != 0.0) input_terms.push_back({i, a, G(i, a)});
      }
    }
  }

  // G tau + c: the part of nu_dot that is constant over an RK4 step.
  template <typename T>
  void InputPart(const T* tau, const Eigen::Vector3d& c, T* out) const {
    for (int i = 0; i < 3; ++i) out[i] = T(c[i]);
    for (const InputTerm& it : input_terms) out[it.row] += it.weight * tau[it.input];
  }

  // nu_dot = sum_t W(:,t) m_t(nu) + input_part.
  template <typename T>
  void Derivative(const T* nu, const T* input_part, T* out) const {
    using std::abs;
    const T &u = nu[0], &v = nu[1], &r = nu[2];
    T m[kMonomials];
    for (int t : monomials) {
      switch (t) {
        case 0:
          m[t] = u;
          break;
        case 1:
          m[t] = v;
          break;
        case 2:
          m[t] = r;
          break;
        case 3:
          m[t] = v * r;
          break;
        case 4:
          m[t] = r * r;
          break;
        case 5:
          m[t] = abs(u) * u;
          break;
        case 6:
          m[t] = u * u * u;
          break;
        case 7:
          m[t] = u * r;
          break;
        case 8:
          m[t] = abs(v) * v;
          break;
        case 9:
          m[t] = u * v;
          break;
        case 10:
          m[t] = abs(r) * r;
          break;
        case 11:
          m[t] = abs(r) * v;
          break;
        default:
          m[t] = abs(v) * r;
          break;
      }
    }
    for (int i = 0; i < 3; ++i) out[i] = input_part[i];
    for (const Term& term : terms) out[term.row] += term.weight * m[term.monomial];
  }

  // d nu_dot / d nu at nu (row-major 3 x 3). |x| is differentiated as
  // Ceres' Jet abs is, with slope +1 at x = 0, so that the analytic Jacobian
  // equals autodiff of Derivative there too.
  void StateJacobian(const double* nu, double* jac) const {
    const double u = nu[0], v = nu[1], r = nu[2];
    const double su = u < 0.0 ? -1.0 : 1.0, sv = v < 0.0 ? -1.0 : 1.0, sr = r < 0.0 ? -1.0 : 1.0;
    double dm[kMonomials][3] = {};
    for (int t : monomials) {
      double* g = dm[t];
      switch (t) {
        case 0:
          g[0] = 1.0;
          break;
        case 1:
          g[1] = 1.0;
          break;
        case 2:
          g[2] = 1.0;
          break;
        case 3:  // v r
          g[1] = r;
          g[2] = v;
          break;
        case 4:  // r^2
          g[2] = 2.0 * r;
          break;
        case 5:  // |u| u
          g[0] = 2.0 * su * u;
          break;
        case 6:  // u^3
          g[0] = 3.0 * u * u;
          break;
        case 7:  // u r
          g[0] = r;
          g[2] = u;
          break;
        case 8:  // |v| v
          g[1] = 2.0 * sv * v;
          break;
        case 9:  // u v
          g[0] = v;
          g[1] = u;
          break;
        case 10:  // |r| r
          g[2] = 2.0 * sr * r;
          break;
        case 11:  // |r| v
          g[1] = sr * r;
          g[2] = sr * v;
          break;
        default:  // |v| r
          g[1] = sv * r;
          g[2] = sv * v;
          break;
      }
    }
    for (int i = 0; i < 9; ++i) jac[i] = 0.0;
    for (const Term& term : terms) {
      for (int a = 0; a < 3; ++a) jac[3 * term.row + a] += term.weight * dm[term.monomial][a];
    }
  }

  // One classic RK4 step of length h with tau held.
  template <typename T>
  void Rk4Step(const T* tau, const Eigen::Vector3d& c, double h, T* nu) const {
    T b[3], k1[3], k2[3], k3[3], k4[3], y[3];
    InputPart(tau, c, b);
    Derivative(nu, b, k1);
    for (int i = 0; i < 3; ++i) y[i] = nu[i] + (0.5 * h) * k1[i];
    Derivative(y, b, k2);
    for (int i = 0; i < 3; ++i) y[i] = nu[i] + (0.5 * h) * k2[i];
    Derivative(y, b, k3);
    for (int i = 0; i < 3; ++i) y[i] = nu[i] + h * k3[i];
    Derivative(y, b, k4);
    for (int i = 0; i < 3; ++i) nu[i] += (h / 6.0) * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]);
  }
};

struct LowerData {
  const LowerLayerOptions* options = nullptr;
  const LowerLayerProblem* problem = nullptr;
  const FlatDynamics* dynamics = nullptr;
  Eigen::Vector3d sqrt_Q;
  Eigen::Vector2d sqrt_R;
  // Per decision input j: sqrt(n_j R_d), n_j the number of prediction steps
  // that move blocking maps to tau(j) (their equal input terms in one).
  std::vector<Eigen::Vector2d> sqrt_input_weight;
  Eigen::Vector3d c;  // M^-1 tau_d of the current problem
  double substep_s = 0.0;

  // Everything but the problem and c, from the options.
  void Prepare(const LowerLayerOptions* o, const FlatDynamics* f) {
    options = o;
    dynamics = f;
    sqrt_Q = o->Q.cwiseSqrt();
    sqrt_R = o->R.cwiseSqrt();
    substep_s = o->dt_s / o->prediction_substeps;
    std::vector<int> count(o->nc, 0);
    for (int k = 0; k < o->np; ++k) ++count[std::min(k, o->nc - 1)];
    sqrt_input_weight.clear();
    for (int j = 0; j < o->nc; ++j) {
      sqrt_input_weight.push_back((static_cast<double>(count[j]) * o->R).cwiseSqrt());
    }
  }
};

// Residuals of SPEC §10 for N_c = NC inputs: for each k = 1..Np the
// tracking term sqrt(Q_d)(nu(k) - nu_ref(k)) (3) after one lower period of
// RK4 steps, then for each j = 0..Nc-1 the input term sqrt(n_j R_d)(tau(j) -
// tau_eq) (2): the n_j equal terms move blocking gives tau(j), in one.
template <int NC>
struct LowerResidual {
  const LowerData* data;

  template <typename T>
  bool operator()(const T* tau, T* residual) const {
    const LowerLayerOptions& o = *data->options;
    const LowerLayerProblem& p = *data->problem;
    T nu[3] = {T(p.nu0[0]), T(p.nu0[1]), T(p.nu0[2])};
    T* r = residual;
    for (int k = 0; k < o.np; ++k) {
      const T* tk = tau + 2 * std::min(k, NC - 1);
      for (int q = 0; q < o.prediction_substeps; ++q) {
        data->dynamics->Rk4Step(tk, data->c, data->substep_s, nu);
      }
      for (int a = 0; a < 3; ++a) *r++ = data->sqrt_Q[a] * (nu[a] - p.nu_ref[k + 1][a]);
    }
    for (int j = 0; j < NC; ++j) {
      for (int a = 0; a < 2; ++a) {
        *r++ = data->sqrt_input_weight[j][a] * (tau[2 * j + a] - p.tau_eq[a]);
      }
    }
    // A diverging prediction is reported as a failed evaluation: Ceres then
    // shrinks its step instead of logging non-finite residuals.
    for (int i = 0; i < LowerResidualCount(o.np, NC); ++i) {
      if (!std::isfinite(ScalarPart(residual[i]))) return false;
    }
    return true;
  }
};

// The residuals of LowerResidual with an analytic Jacobian: forward
// sensitivities S = d nu / d tau through each RK4 step (tau(b) held, b the
// move-blocked input of the step),
//   K_i = F(y_i) dY_i + G E_b,  dY_1 = S,  dY_2 = S + h/2 K_1,
//   dY_3 = S + h/2 K_2,  dY_4 = S + h K_3,  S <- S + h/6 (K_1 + 2 K_2 + 2 K_3 + K_4),
// with F = d nu_dot / d nu (FlatDynamics::StateJacobian), G = M^-1 B and E_b
// the columns of tau(b); only the columns of tau(0..b) are nonzero. Rows:
// sqrt(Q_d) S(k) for the tracking terms, sqrt(n_j R_d) on tau(j) for the
// input terms. The residual values are the functor's, evaluated on doubles.
template <int NC>
class LowerCostFunction final : public ceres::CostFunction {
 public:
  LowerCostFunction(const LowerData* data, int residuals) : functor_{data} {
    set_num_residuals(residuals);
    mutable_parameter_block_sizes()->push_back(2 * NC);
  }

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override {
    const double* tau = parameters[0];
    if (!functor_(tau, residuals)) return false;
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;
    constexpr int n = 2 * NC;
    const LowerData& d = *functor_.data;
    const LowerLayerOptions& o = *d.options;
    const LowerLayerProblem& p = *d.problem;
    const FlatDynamics& f = *d.dynamics;
    const double h = d.substep_s;
    double* row = jacobians[0];
    std::fill(row, row + num_residuals() * n, 0.0);
    double nu[3] = {p.nu0[0], p.nu0[1], p.nu0[2]};
    double sens[3][n] = {};
    for (int k = 0; k < o.np; ++k) {
      const int b = std::min(k, NC - 1);
      const int cols = 2 * b + 2;  // tau(0..b)
      for (int q = 0; q < o.prediction_substeps; ++q) {
        Rk4Sensitivity(f, tau + 2 * b, 2 * b, cols, d.c, h, nu, sens);
      }
      for (int a = 0; a < 3; ++a, row += n) {
        for (int i = 0; i < cols; ++i) row[i] = d.sqrt_Q[a] * sens[a][i];
      }
    }
    for (int j = 0; j < NC; ++j) {
      for (int a = 0; a < 2; ++a, row += n) row[2 * j + a] = d.sqrt_input_weight[j][a];
    }
    return true;
  }

 private:
  // One RK4 step of nu and of the first `cols` columns of its sensitivity;
  // tau(b) starts at column `first`.
  static void Rk4Sensitivity(const FlatDynamics& f, const double* tk, int first, int cols,
                             const Eigen::Vector3d& c, double h, double* nu,
                             double (*sens)[2 * NC]) {
    // The stage points as FlatDynamics::Rk4Step forms them.
    const double step[4] = {0.0, 0.5 * h, 0.5 * h, h};
    double input_part[3], y[3], k[4][3], jac[9];
    double dy[3][2 * NC], dk[4][3][2 * NC];
    f.InputPart(tk, c, input_part);
    for (int stage = 0; stage < 4; ++stage) {
      for (int a = 0; a < 3; ++a) {
        if (stage == 0) {
          y[a] = nu[a];
          for (int i = 0; i < cols; ++i) dy[a][i] = sens[a][i];
        } else {
          y[a] = nu[a] + step[stage] * k[stage - 1][a];
          for (int i = 0; i < cols; ++i) dy[a][i] = sens[a][i] + step[stage] * dk[stage - 1][a][i];
        }
      }
      f.Derivative(y, input_part, k[stage]);
      f.StateJacobian(y, jac);
      for (int a = 0; a < 3; ++a) {
        for (int i = 0; i < cols; ++i) {
          dk[stage][a][i] =
              jac[3 * a] * dy[0][i] + jac[3 * a + 1] * dy[1][i] + jac[3 * a + 2] * dy[2][i];
        }
      }
      for (const FlatDynamics::InputTerm& it : f.input_terms) {
        dk[stage][it.row][first + it.input] += it.weight;
      }
    }
    for (int a = 0; a < 3; ++a) {
      nu[a] += (h / 6.0) * (k[0][a] + 2.0 * (k[1][a] + k[2][a]) + k[3][a]);
      for (int i = 0; i < cols; ++i) {
        sens[a][i] +=
            (h / 6.0) * (dk[0][a][i] + 2.0 * (dk[1][a][i] + dk[2][a][i]) + dk[3][a][i]);
      }
    }
  }

  LowerResidual<NC> functor_;
};

}  // namespace

namespace internal {

bool EvaluateLowerResiduals(const VesselModel& model,
                            const LowerLayerOptions& options,
                            const LowerLayerProblem& problem,
                            const std::vector<double>& tau,
                            LowerJacobian method,
                            std::vector<double>* residuals,
                            std::vector<double>* jacobian) {
  const FlatDynamics dynamics(model);
  LowerData data;
  data.Prepare(&options, &dynamics);
  data.problem = &problem;
  data.c = model.M_inv * problem.tau_d;
  const int count_residuals = LowerResidualCount(options.np, options.nc);
  std::unique_ptr<ceres::CostFunction> cost(
      DispatchControlHorizon(options.nc, [&]<int NC>() -> ceres::CostFunction* {
        if (method == LowerJacobian::kAnalytic) {
          return new LowerCostFunction<NC>(&data, count_residuals);
        }
        return new ceres::AutoDiffCostFunction<LowerResidual<NC>, ceres::DYNAMIC, 2 * NC>(
            new LowerResidual<NC>{&data}, count_residuals);
      }));
  residuals->assign(count_residuals, 0.0);
  jacobian->assign(static_cast<size_t>(count_residuals) * tau.size(), 0.0);
  const double* parameters[] = {tau.data()};
  double* jacobians[] = {jacobian->data()};
  return cost->Evaluate(parameters, residuals->data(), jacobians);
}

}  // namespace internal

namespace {

// The velocities nu(0..N_p) under the inputs held (move blocking) past N_c.
void LowerRollout(const VesselModel& model,
                  const LowerLayerOptions& o,
                  const Eigen::Vector3d& nu0,
                  const Eigen::Vector3d& tau_d,
                  const std::vector<Eigen::Vector2d>& inputs,
                  std::vector<Eigen::Vector3d>* trajectory) {
  trajectory->resize(o.np + 1);
  (*trajectory)[0] = nu0;
  Eigen::Vector3d nu = nu0;
  const int nc = static_cast<int>(inputs.size());
  for (int k = 0; k < o.np; ++k) {
    for (int q = 0; q < o.prediction_substeps; ++q) {
      nu = Rk4VelocityStep<double>(model, nu, inputs[std::min(k, nc - 1)], tau_d,
                                   o.dt_s / o.prediction_substeps);
    }
    (*trajectory)[k + 1] = nu;
  }
}

}  // namespace

double LowerCost(const VesselModel& model,
                 const LowerLayerOptions& o,
                 const LowerLayerProblem& p,
                 const std::vector<Eigen::Vector2d>& inputs) {
  std::vector<Eigen::Vector3d> nu;
  LowerRollout(model, o, p.nu0, p.tau_d, inputs, &nu);
  const int nc = static_cast<int>(inputs.size());
  double cost = 0.0;
  for (int k = 0; k < o.np; ++k) {
    cost += (o.R.array() * (inputs[std::min(k, nc - 1)] - p.tau_eq).array().square()).sum();
    cost += (o.Q.array() * (nu[k + 1] - p.nu_ref[k + 1]).array().square()).sum();
  }
  return cost;
}

struct LowerLayerSolver::Impl {
  explicit Impl(const VesselModel& model) : dynamics(model) {}
  FlatDynamics dynamics;
  LowerData data;
  std::unique_ptr<internal::BoxedProblem> problem;
  internal::BoxedProblem::Result result;
  std::unique_ptr<LowerReferenceSolver> reference;  // `reference` backend only
};

LowerLayerSolver::LowerLayerSolver(const VesselModel& model, const LowerLayerOptions& options)
    : model_(internal::ValidatedModel(model, "LowerLayerSolver")),
      options_(internal::Validated(options)),
      impl_(std::make_unique<Impl>(model_)) {
  Impl& im = *impl_;
  im.data.Prepare(&options_, &im.dynamics);
  // The structure never changes: one problem for the life of the workspace.
  const int residuals = LowerResidualCount(options_.np, options_.nc);
  ceres::CostFunction* cost = internal::DispatchControlHorizon(options_.nc, [&]<int NC>() {
    return static_cast<ceres::CostFunction*>(new LowerCostFunction<NC>(&im.data, residuals));
  });
  std::vector<double> lo, hi;
  for (int k = 0; k < options_.nc; ++k) {
    for (int a = 0; a < 2; ++a) {
      lo.push_back(options_.input_min[a]);
      hi.push_back(options_.input_max[a]);
    }
  }
  im.problem = std::make_unique<internal::BoxedProblem>(
      cost, lo, hi, internal::LayerSolverOptions(options_.function_tolerance, options_.max_iterations));
  if (options_.solver == SolverBackend::kReference) {
    // Throws std::invalid_argument when the prediction takes more than one
    // RK4 step per period (the scenario reader refuses that case first).
    im.reference = std::make_unique<LowerReferenceSolver>(model_, options_);
  }
}

LowerLayerSolver::~LowerLayerSolver() = default;

void LowerLayerSolver::Solve(const LowerLayerProblem& problem, LowerLayerSolution* solution) {
  SolveInjected(problem, solution, SolveFault::kNone);
}

void LowerLayerSolver::SolveInjected(const LowerLayerProblem& problem,
                                     LowerLayerSolution* solution,
                                     SolveFault fault) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& im = *impl_;
  const int nc = options_.nc;
  if (!internal::SolvedByReference(im.reference.get(), problem, solution, fault)) {
    const int reference_iterations = solution->fallback ? solution->iterations : 0;
    im.data.problem = &problem;
    im.data.c = model_.M_inv * problem.tau_d;
    double* x = im.problem->x();
    for (int k = 0; k < nc; ++k) {
      x[2 * k] = problem.warm_start[k][0];
      x[2 * k + 1] = problem.warm_start[k][1];
    }
    im.problem->Solve(&im.result);
    solution->status = internal::StatusOf(im.result.termination);
    solution->iterations = reference_iterations + im.result.iterations;
    solution->inputs.resize(nc);
    for (int k = 0; k < nc; ++k) solution->inputs[k] = Eigen::Vector2d(x[2 * k], x[2 * k + 1]);
    solution->cost = im.result.cost;
  }
  if (fault == SolveFault::kFailure) solution->status = SolveStatus::kFailure;
  if (fault == SolveFault::kNonFinite) {
    solution->inputs[0][0] = std::numeric_limits<double>::quiet_NaN();
  }
  bool finite = true;
  for (int k = 0; k < nc; ++k) finite = finite && solution->inputs[k].allFinite();
  if (!finite) solution->status = SolveStatus::kFailure;
  if (solution->status == SolveStatus::kFailure) {
    for (int k = 0; k < nc; ++k) {
      solution->inputs[k] =
          problem.warm_start[k].cwiseMax(options_.input_min).cwiseMin(options_.input_max);
    }
  }
  LowerRollout(model_, options_, problem.nu0, problem.tau_d, solution->inputs,
               &solution->trajectory);
  if (solution->status == SolveStatus::kFailure) {
    solution->cost = LowerCost(model_, options_, problem, solution->inputs);
  }
  solution->solve_us = internal::MicrosecondsSince(t0);
}

}  // namespace usvdmpc
