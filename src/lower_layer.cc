#include "usvdmpc/lower_layer.h"

#include <algorithm>
#include <cmath>

#include "layer_common.h"

namespace usvdmpc {

using internal::ScalarPart;

int LowerResidualCount(int np) { return 5 * np; }

namespace {

struct LowerData {
  const VesselModel* model = nullptr;
  const LowerLayerOptions* options = nullptr;
  const LowerLayerProblem* problem = nullptr;
  Eigen::Vector3d sqrt_Q;
  Eigen::Vector2d sqrt_R;
  double substep_s = 0.0;
};

// Residuals of SPEC §10 for N_c = NC inputs: for each k = 0..Np-1 the input
// term sqrt(R_d)(tau(k) - tau_eq) (2), then the tracking term
// sqrt(Q_d)(nu(k+1) - nu_ref(k+1)) (3) after one RK4 step of the dynamics.
template <int NC>
struct LowerResidual {
  const LowerData* data;

  template <typename T>
  bool operator()(const T* tau, T* residual) const {
    const LowerLayerOptions& o = *data->options;
    const LowerLayerProblem& p = *data->problem;
    Eigen::Matrix<T, 3, 1> nu = p.nu0.cast<T>();
    T* r = residual;
    for (int k = 0; k < o.np; ++k) {
      const T* tk = tau + 2 * std::min(k, NC - 1);
      const Eigen::Matrix<T, 2, 1> tau_k(tk[0], tk[1]);
      for (int a = 0; a < 2; ++a) *r++ = data->sqrt_R[a] * (tk[a] - p.tau_eq[a]);
      for (int q = 0; q < o.prediction_substeps; ++q) {
        nu = Rk4VelocityStep<T>(*data->model, nu, tau_k, p.tau_d, data->substep_s);
      }
      for (int a = 0; a < 3; ++a) *r++ = data->sqrt_Q[a] * (nu[a] - p.nu_ref[k + 1][a]);
    }
    // A diverging prediction is reported as a failed evaluation: Ceres then
    // shrinks its step instead of logging non-finite residuals.
    for (int i = 0; i < LowerResidualCount(o.np); ++i) {
      if (!std::isfinite(ScalarPart(residual[i]))) return false;
    }
    return true;
  }
};

}  // namespace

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
  LowerData data;
  std::unique_ptr<ceres::Problem> problem;
  std::vector<double> params;
  ceres::Solver::Options solver_options;
  ceres::Solver::Summary summary;
};

LowerLayerSolver::LowerLayerSolver(const VesselModel& model, const LowerLayerOptions& options)
    : model_(model), options_(options), impl_(std::make_unique<Impl>()) {
  Impl& im = *impl_;
  im.data.model = &model_;
  im.data.options = &options_;
  im.data.sqrt_Q = options_.Q.cwiseSqrt();
  im.data.sqrt_R = options_.R.cwiseSqrt();
  im.data.substep_s = options_.dt_s / options_.prediction_substeps;
  im.solver_options =
      internal::LayerSolverOptions(options_.function_tolerance, options_.max_iterations);
  // The structure never changes: one problem for the life of the workspace.
  im.problem = std::make_unique<ceres::Problem>();
  const int residuals = LowerResidualCount(options_.np);
  ceres::CostFunction* cost = internal::DispatchControlHorizon(options_.nc, [&]<int NC>() {
    return static_cast<ceres::CostFunction*>(
        new ceres::AutoDiffCostFunction<LowerResidual<NC>, ceres::DYNAMIC, 2 * NC>(
            new LowerResidual<NC>{&im.data}, residuals));
  });
  im.params.assign(2 * options_.nc, 0.0);
  im.problem->AddResidualBlock(cost, nullptr, im.params.data());
  for (int k = 0; k < options_.nc; ++k) {
    for (int a = 0; a < 2; ++a) {
      im.problem->SetParameterLowerBound(im.params.data(), 2 * k + a, options_.input_min[a]);
      im.problem->SetParameterUpperBound(im.params.data(), 2 * k + a, options_.input_max[a]);
    }
  }
}

LowerLayerSolver::~LowerLayerSolver() = default;

void LowerLayerSolver::Solve(const LowerLayerProblem& problem, LowerLayerSolution* solution) {
  const auto t0 = std::chrono::steady_clock::now();
  Impl& im = *impl_;
  im.data.problem = &problem;
  const int nc = options_.nc;
  for (int k = 0; k < nc; ++k) {
    const Eigen::Vector2d w =
        problem.warm_start[k].cwiseMax(options_.input_min).cwiseMin(options_.input_max);
    im.params[2 * k] = w[0];
    im.params[2 * k + 1] = w[1];
  }
  ceres::Solve(im.solver_options, im.problem.get(), &im.summary);

  solution->status = internal::StatusOf(im.summary);
  solution->iterations = im.summary.num_successful_steps + im.summary.num_unsuccessful_steps;
  solution->inputs.resize(nc);
  bool finite = true;
  for (int k = 0; k < nc; ++k) {
    solution->inputs[k] = Eigen::Vector2d(im.params[2 * k], im.params[2 * k + 1]);
    finite = finite && solution->inputs[k].allFinite();
  }
  if (!finite) solution->status = SolveStatus::kFailure;
  if (solution->status == SolveStatus::kFailure) {
    for (int k = 0; k < nc; ++k) {
      solution->inputs[k] =
          problem.warm_start[k].cwiseMax(options_.input_min).cwiseMin(options_.input_max);
    }
  }
  LowerRollout(model_, options_, problem.nu0, problem.tau_d, solution->inputs,
               &solution->trajectory);
  solution->cost = 2.0 * im.summary.final_cost;
  solution->solve_us = internal::MicrosecondsSince(t0);
}

}  // namespace usvdmpc
