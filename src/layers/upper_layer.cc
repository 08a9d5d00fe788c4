#include "usvdmpc/layers/upper_layer.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "layers/layer_common.h"
#include "layers/options_check.h"
#include "layers/upper_residuals.h"
#include "usvdmpc/model/kinematics.h"
#include "usvdmpc/layers/reference_solver.h"

namespace usvdmpc {

using internal::ScalarPart;

// The decision vector is 3 N_c values, held in BoxedProblem's 64-bit masks.
static_assert(3 * kMaxControlHorizon <= internal::BoxedProblem::kMaxVariables,
              "kMaxControlHorizon: 3 N_c upper-layer inputs must fit BoxedProblem's masks");

int UpperResidualCount(int np, int nc, bool use_assumed, int num_neighbours, bool rate_term) {
  return 3 * np * (2 + (use_assumed ? 1 : 0) + num_neighbours) + 3 + (rate_term ? 3 * nc : 0);
}

namespace {

// Everything the residual functor reads, refreshed before each solve.
struct UpperData {
  const UpperLayerOptions* options = nullptr;
  const UpperLayerProblem* problem = nullptr;
  Eigen::Vector3d sqrt_terminal, sqrt_rate;
  // Per step k = 1..Np: the sum W(k) of the state weights of every term at
  // z(k) (Q, F if the F term, G per neighbour, W_T at Np) and sqrt(W(k)).
  std::vector<Eigen::Vector3d> weight_sum, sqrt_weight_sum;
  // Per decision input j: sqrt(n_j R), n_j the number of prediction steps
  // k = 0..Np-1 that move blocking maps to u(j).
  std::vector<Eigen::Vector3d> sqrt_input_weight;

  // The weights of options o (kept by pointer: it outlives the data).
  void Prepare(const UpperLayerOptions* o) {
    options = o;
    sqrt_terminal = o->terminal.cwiseSqrt();
    sqrt_rate = o->rate.cwiseSqrt();
    weight_sum.assign(o->np + 1, Eigen::Vector3d::Zero());
    sqrt_weight_sum.assign(o->np + 1, Eigen::Vector3d::Zero());
    std::vector<int> count(o->nc, 0);
    for (int k = 0; k < o->np; ++k) ++count[std::min(k, o->nc - 1)];
    sqrt_input_weight.clear();
    for (int j = 0; j < o->nc; ++j) {
      sqrt_input_weight.push_back((static_cast<double>(count[j]) * o->R).cwiseSqrt());
    }
  }

  // W(k) for the problem's structure (F term, number of neighbours).
  void Weigh(const UpperLayerProblem& p) {
    const UpperLayerOptions& o = *options;
    for (int k = 1; k <= o.np; ++k) {
      Eigen::Vector3d w = o.Q;
      if (p.use_assumed) w += o.F;
      w += static_cast<double>(p.neighbours.size()) * o.G;
      if (k == o.np) w += o.terminal;
      weight_sum[k] = w;
      sqrt_weight_sum[k] = w.cwiseSqrt();
    }
  }
};

// Number of residuals of the merged Ceres problem (below).
int MergedResidualCount(int np, int nc, bool rate_term) {
  return 3 * np + 3 * nc + 1 + (rate_term ? 3 * nc : 0);
}

// One weighted residual per component for every term at the same state.
// The terms at z(k) (tracking, assumed state, each neighbour, the terminal
// one at Np) are squares of the same z(k) against different targets a_t,
// with weights w_t, so with d_t = z - a_t (heading wrapped), W = sum w_t and
// d_bar = sum w_t d_t / W:
//   sum_t w_t d_t^2 = W d_bar^2 + sum_t w_t (d_t - d_bar)^2,
// where the second sum does not depend on z (the d_t differ by constants;
// the heading's wrap shifts are piecewise constant). One residual
// sqrt(W) d_bar per component gives the same gradient and the same
// Gauss-Newton matrix as the 3 + nn terms, and the constant, collected in
// one last residual with a zero Jacobian row, keeps the cost (and so Ceres'
// relative function-tolerance test) as it was.
struct MergedTerms {
  double weighted = 0.0;  // sum w_t d_t
  double weighted_square = 0.0;  // sum w_t d_t^2
  void Add(double w, double d) {
    weighted += w * d;
    weighted_square += w * d * d;
  }
};

// Wraps a heading difference to (-pi, pi]; the common case needs no fmod.
inline double WrapDifference(double d) { return d > kPi || d <= -kPi ? WrapAngle(d) : d; }

// Residuals of SPEC §7 for N_c = NC decision inputs, merged: for each
// k = 1..Np the three state residuals sqrt(W(k)) d_bar(k) (above), then for
// each j = 0..Nc-1 the input term sqrt(n_j R)(u(j) - V_des) (n_j equal
// terms of move blocking in one), the rate terms sqrt(W_D)(u(j) - u(j-1))
// and last sqrt(sum of the constants).
template <int NC>
struct UpperResidual {
  const UpperData* data;

  template <typename T>
  bool operator()(const T* u, T* residual) const {
    const UpperLayerOptions& o = *data->options;
    const UpperLayerProblem& p = *data->problem;
    const double T_s = o.dt_s;
    T x(p.z0.x()), y(p.z0.y()), psi(p.z0.z());
    const double c0 = std::cos(p.z0.z()), s0 = std::sin(p.z0.z());
    T* r = residual;
    double constant = 0.0;
    for (int k = 0; k < o.np; ++k) {
      const T* uk = u + 3 * std::min(k, NC - 1);
      if (o.frozen_heading) {
        KinematicStep(c0, s0, uk[0], uk[1], uk[2], T_s, p.d_hat, &x, &y, &psi);
      } else {
        using std::cos;
        using std::sin;
        const T c = cos(psi), s = sin(psi);
        KinematicStep(c, s, uk[0], uk[1], uk[2], T_s, p.d_hat, &x, &y, &psi);
      }
      const int kk = k + 1;
      const double zx = ScalarPart(x), zy = ScalarPart(y), zpsi = ScalarPart(psi);
      MergedTerms terms[3];
      const auto add = [&](const Eigen::Vector3d& w, double tx, double ty, double tpsi) {
        terms[0].Add(w.x(), zx - tx);
        terms[1].Add(w.y(), zy - ty);
        terms[2].Add(w.z(), WrapDifference(zpsi - tpsi));
      };
      const Eigen::Vector3d& zd = p.z_des[kk];
      add(o.Q, zd.x(), zd.y(), zd.z());
      if (p.use_assumed) {
        const Eigen::Vector3d& za = p.z_assumed[kk];
        add(o.F, za.x(), za.y(), za.z());
      }
      for (const UpperNeighbour& nb : p.neighbours) {
        const Eigen::Vector3d& zj = nb.trajectory[kk];
        add(o.G, zj.x() + nb.offset_difference.x(), zj.y() + nb.offset_difference.y(), zj.z());
      }
      if (kk == o.np) add(o.terminal, zd.x(), zd.y(), zd.z());
      const T* state[3] = {&x, &y, &psi};
      const double scalar[3] = {zx, zy, zpsi};
      for (int a = 0; a < 3; ++a) {
        const double w = data->weight_sum[kk][a];
        if (w == 0.0) {
          *r++ = T(0.0);
          continue;
        }
        const double d_bar = terms[a].weighted / w;
        // sqrt(W) (z - z_bar) with z_bar = z - d_bar: the value sqrt(W)
        // d_bar, the derivative sqrt(W) dz.
        *r++ = data->sqrt_weight_sum[kk][a] * (*state[a] - (scalar[a] - d_bar));
        constant += std::max(0.0, terms[a].weighted_square - terms[a].weighted * d_bar);
      }
    }
    for (int j = 0; j < NC; ++j) {
      for (int a = 0; a < 3; ++a) {
        *r++ = data->sqrt_input_weight[j][a] * (u[3 * j + a] - p.v_des[a]);
      }
    }
    if (o.has_rate_term()) {
      // sqrt(W_D)(u(j) - u(j-1)), u(-1) the measured velocity.
      for (int a = 0; a < 3; ++a) *r++ = data->sqrt_rate[a] * (u[a] - p.u_prev[a]);
      for (int j = 1; j < NC; ++j) {
        for (int a = 0; a < 3; ++a) *r++ = data->sqrt_rate[a] * (u[3 * j + a] - u[3 * (j - 1) + a]);
      }
    }
    *r++ = T(std::sqrt(constant));
    for (T* q = residual; q != r; ++q) {
      if (!std::isfinite(ScalarPart(*q))) return false;
    }
    return true;
  }
};

// UpperResidual with its Jacobian by forward sensitivities instead of
// autodiff through the rollout (bench/README.md: the jets were most of the
// functor's time). S(k) = dz(k)/du (3 x 3 N_c), S(0) = 0 (z(0) is
// measured); for k = 0..Np-1, j = min(k, N_c - 1), (u, v, r) = u(j), and
// c, s = cos, sin of the rotating heading (psi(k); psi(0) when frozen):
//   S_x(k+1)   = S_x(k) - T (s u + c v) S_psi(k) + T (c e_u(j) - s e_v(j))
//   S_y(k+1)   = S_y(k) + T (c u - s v) S_psi(k) + T (s e_u(j) + c e_v(j))
//   S_psi(k+1) = S_psi(k) + T e_r(j)
// (the S_psi terms only for the nonlinear kinematics), e_a(j) the row unit
// vector of component a of u(j). Rows: sqrt(W(k)) S(k) at z(k) (the heading
// wrap is a constant shift); sqrt(n_j R) on u(j); the rate rows sqrt(W_D)
// (e(j) - e(j-1)); zero for the constant. The residual values are the
// functor's, evaluated on doubles.
template <int NC>
class UpperCostFunction final : public ceres::CostFunction {
 public:
  UpperCostFunction(const UpperData* data, int residuals) : functor_{data} {
    set_num_residuals(residuals);
    mutable_parameter_block_sizes()->push_back(3 * NC);
  }

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override {
    const double* u = parameters[0];
    if (!functor_(u, residuals)) return false;
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;
    constexpr int n = 3 * NC;
    const UpperData& d = *functor_.data;
    const UpperLayerOptions& o = *d.options;
    const UpperLayerProblem& p = *d.problem;
    const double T_s = o.dt_s;
    double* row = jacobians[0];
    std::fill(row, row + num_residuals() * n, 0.0);
    double sx[n] = {}, sy[n] = {}, spsi[n] = {};
    double psi = p.z0.z();
    double c = std::cos(psi), s = std::sin(psi);
    for (int k = 0; k < o.np; ++k) {
      const int j = std::min(k, NC - 1);
      const double* uk = u + 3 * j;
      if (!o.frozen_heading) {
        if (k > 0) {
          c = std::cos(psi);
          s = std::sin(psi);
        }
        // S_psi(k) is nonzero only in the r columns of u(0..j).
        const double gx = -T_s * (s * uk[0] + c * uk[1]);
        const double gy = T_s * (c * uk[0] - s * uk[1]);
        for (int i = 2; i <= 3 * j + 2; i += 3) {
          sx[i] += gx * spsi[i];
          sy[i] += gy * spsi[i];
        }
      }
      sx[3 * j] += T_s * c;
      sx[3 * j + 1] -= T_s * s;
      sy[3 * j] += T_s * s;
      sy[3 * j + 1] += T_s * c;
      spsi[3 * j + 2] += T_s;
      psi += T_s * uk[2];
      const double* sensitivity[3] = {sx, sy, spsi};
      for (int a = 0; a < 3; ++a, row += n) {
        const double w = d.sqrt_weight_sum[k + 1][a];
        for (int i = 0; i <= 3 * j + 2; ++i) row[i] = w * sensitivity[a][i];
      }
    }
    for (int j = 0; j < NC; ++j) {
      for (int a = 0; a < 3; ++a, row += n) row[3 * j + a] = d.sqrt_input_weight[j][a];
    }
    if (o.has_rate_term()) {
      for (int a = 0; a < 3; ++a, row += n) row[a] = d.sqrt_rate[a];
      for (int j = 1; j < NC; ++j) {
        for (int a = 0; a < 3; ++a, row += n) {
          row[3 * j + a] = d.sqrt_rate[a];
          row[3 * (j - 1) + a] = -d.sqrt_rate[a];
        }
      }
    }
    return true;  // the constant's row stays zero
  }

 private:
  UpperResidual<NC> functor_;
};

}  // namespace

void UpperRollout(const UpperLayerOptions& o,
                  const Eigen::Vector3d& z0,
                  const Eigen::Vector2d& d_hat,
                  const std::vector<Eigen::Vector3d>& inputs,
                  std::vector<Eigen::Vector3d>* trajectory) {
  trajectory->resize(o.np + 1);
  (*trajectory)[0] = z0;
  Eigen::Vector3d z = z0;
  const int nc = static_cast<int>(inputs.size());
  for (int k = 0; k < o.np; ++k) {
    const Eigen::Vector3d& u = inputs[std::min(k, nc - 1)];
    z = KinematicStep(z, u, o.frozen_heading ? z0.z() : z.z(), o.dt_s, d_hat);
    (*trajectory)[k + 1] = z;
  }
}

double UpperCost(const UpperLayerOptions& o,
                 const UpperLayerProblem& p,
                 const std::vector<Eigen::Vector3d>& inputs) {
  std::vector<Eigen::Vector3d> z;
  UpperRollout(o, p.z0, p.d_hat, inputs, &z);
  const int nc = static_cast<int>(inputs.size());
  auto weighted = [](const Eigen::Vector3d& w, Eigen::Vector3d e) {
    e.z() = WrapAngle(e.z());
    return (w.array() * e.array().square()).sum();
  };
  double cost = 0.0;
  for (int k = 0; k < o.np; ++k) {
    cost += (o.R.array() * (inputs[std::min(k, nc - 1)] - p.v_des).array().square()).sum();
    const Eigen::Vector3d& zk = z[k + 1];
    cost += weighted(o.Q, zk - p.z_des[k + 1]);
    if (p.use_assumed) cost += weighted(o.F, zk - p.z_assumed[k + 1]);
    for (const UpperNeighbour& nb : p.neighbours) {
      Eigen::Vector3d e = zk - nb.trajectory[k + 1];
      e.head<2>() -= nb.offset_difference;
      cost += weighted(o.G, e);
    }
  }
  cost += weighted(o.terminal, z[o.np] - p.z_des[o.np]);
  if (o.has_rate_term()) {
    for (int j = 0; j < nc; ++j) {
      const Eigen::Vector3d d = inputs[j] - (j == 0 ? p.u_prev : inputs[j - 1]);
      cost += (o.rate.array() * d.array().square()).sum();
    }
  }
  return cost;
}

struct UpperLayerSolver::Impl {
  UpperData data;
  // One Ceres problem for every structure: with the terms at each state
  // merged, the residual count no longer depends on the F term or the
  // number of neighbours.
  std::unique_ptr<internal::BoxedProblem> problem;
  internal::BoxedProblem::Result result;
  std::unique_ptr<UpperReferenceSolver> reference;  // `reference` backend only
};

namespace internal {

bool EvaluateUpperResiduals(const UpperLayerOptions& options,
                            const UpperLayerProblem& problem,
                            const std::vector<double>& u,
                            UpperJacobian method,
                            std::vector<double>* residuals,
                            std::vector<double>* jacobian) {
  UpperData data;
  data.Prepare(&options);
  data.problem = &problem;
  data.Weigh(problem);
  const int count = MergedResidualCount(options.np, options.nc, options.has_rate_term());
  std::unique_ptr<ceres::CostFunction> cost(
      DispatchControlHorizon(options.nc, [&]<int NC>() -> ceres::CostFunction* {
        if (method == UpperJacobian::kAnalytic) return new UpperCostFunction<NC>(&data, count);
        return new ceres::AutoDiffCostFunction<UpperResidual<NC>, ceres::DYNAMIC, 3 * NC>(
            new UpperResidual<NC>{&data}, count);
      }));
  residuals->assign(count, 0.0);
  jacobian->assign(static_cast<size_t>(count) * u.size(), 0.0);
  const double* parameters[] = {u.data()};
  double* jacobians[] = {jacobian->data()};
  return cost->Evaluate(parameters, residuals->data(), jacobians);
}

}  // namespace internal

UpperLayerSolver::UpperLayerSolver(const UpperLayerOptions& options)
    : options_(internal::Validated(options)), impl_(std::make_unique<Impl>()) {
  Impl& im = *impl_;
  const UpperLayerOptions& o = options_;
  im.data.Prepare(&options_);
  const int residuals = MergedResidualCount(o.np, o.nc, o.has_rate_term());
  ceres::CostFunction* cost = internal::DispatchControlHorizon(o.nc, [&]<int NC>() {
    return static_cast<ceres::CostFunction*>(new UpperCostFunction<NC>(&im.data, residuals));
  });
  std::vector<double> lo, hi;
  for (int k = 0; k < o.nc; ++k) {
    for (int a = 0; a < 3; ++a) {
      lo.push_back(o.input_min[a]);
      hi.push_back(o.input_max[a]);
    }
  }
  im.problem = std::make_unique<internal::BoxedProblem>(
      cost, lo, hi, internal::LayerSolverOptions(o.function_tolerance, o.max_iterations));
  if (o.solver == SolverBackend::kReference) {
    im.reference = std::make_unique<UpperReferenceSolver>(o);
  }
}

UpperLayerSolver::~UpperLayerSolver() = default;

void UpperLayerSolver::Solve(const UpperLayerProblem& problem, UpperLayerSolution* solution) {
  SolveInjected(problem, solution, SolveFault::kNone);
}

void UpperLayerSolver::SolveInjected(const UpperLayerProblem& problem,
                                     UpperLayerSolution* solution,
                                     SolveFault fault) {
  Impl& im = *impl_;
  const auto t0 = std::chrono::steady_clock::now();
  const int nc = options_.nc;
  if (!internal::SolvedByReference(im.reference.get(), problem, solution, fault)) {
    // Ceres, from the warm start (a fallback solve ends where the Ceres
    // backend would).
    const int reference_iterations = solution->fallback ? solution->iterations : 0;
    im.data.problem = &problem;
    im.data.Weigh(problem);
    double* x = im.problem->x();
    // BoxedProblem clamps the warm start into the box (Ceres rejects an
    // infeasible initial point).
    for (int k = 0; k < nc; ++k) {
      for (int a = 0; a < 3; ++a) x[3 * k + a] = problem.warm_start[k][a];
    }
    im.problem->Solve(&im.result);
    solution->status = internal::StatusOf(im.result.termination);
    solution->iterations = reference_iterations + im.result.iterations;
    solution->inputs.resize(nc);
    for (int k = 0; k < nc; ++k) {
      solution->inputs[k] = Eigen::Vector3d(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
    }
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
    // Fall back on the warm start (the shifted previous plan), kept in bounds.
    for (int k = 0; k < nc; ++k) {
      solution->inputs[k] =
          problem.warm_start[k].cwiseMax(options_.input_min).cwiseMin(options_.input_max);
    }
  }
  UpperRollout(options_, problem.z0, problem.d_hat, solution->inputs, &solution->trajectory);
  if (solution->status == SolveStatus::kFailure) {
    solution->cost = UpperCost(options_, problem, solution->inputs);
  }
  Eigen::Vector3d terminal = solution->trajectory[options_.np] - problem.z_des[options_.np];
  terminal.z() = WrapAngle(terminal.z());
  solution->terminal_residual = im.data.sqrt_terminal.cwiseProduct(terminal).norm();
  solution->solve_us = internal::MicrosecondsSince(t0);
}

}  // namespace usvdmpc
