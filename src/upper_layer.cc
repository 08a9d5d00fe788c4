#include "usvdmpc/upper_layer.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "layer_common.h"
#include "usvdmpc/kinematics.h"

namespace usvdmpc {

using internal::ScalarPart;
using internal::WrappedDifference;

int UpperResidualCount(int np, int nc, bool use_assumed, int num_neighbours, bool rate_term) {
  return 3 * np * (2 + (use_assumed ? 1 : 0) + num_neighbours) + 3 + (rate_term ? 3 * nc : 0);
}

namespace {

// Everything the residual functor reads, refreshed before each solve.
struct UpperData {
  const UpperLayerOptions* options = nullptr;
  const UpperLayerProblem* problem = nullptr;
  Eigen::Vector3d sqrt_Q, sqrt_R, sqrt_F, sqrt_G, sqrt_terminal, sqrt_rate;
};

// Residuals of SPEC §7 for N_c = NC decision inputs, in this order: for each
// k = 0..Np-1 the input term sqrt(R)(u(k) - V_des), then at k+1 the tracking
// term sqrt(Q)(z - z_des), the assumed-state term sqrt(F)(z - z_a) and one
// formation term sqrt(G)(z - z_j - (o_i - o_j)) per neighbour; last the
// terminal term sqrt(W_T)(z(Np) - z_des(Np)). 3 residuals per term.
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
    for (int k = 0; k < o.np; ++k) {
      const T* uk = u + 3 * std::min(k, NC - 1);
      for (int a = 0; a < 3; ++a) *r++ = data->sqrt_R[a] * (uk[a] - p.v_des[a]);
      if (o.frozen_heading) {
        KinematicStep(c0, s0, uk[0], uk[1], uk[2], T_s, p.d_hat, &x, &y, &psi);
      } else {
        using std::cos;
        using std::sin;
        const T c = cos(psi), s = sin(psi);
        KinematicStep(c, s, uk[0], uk[1], uk[2], T_s, p.d_hat, &x, &y, &psi);
      }
      const int kk = k + 1;
      const Eigen::Vector3d& zd = p.z_des[kk];
      *r++ = data->sqrt_Q[0] * (x - zd.x());
      *r++ = data->sqrt_Q[1] * (y - zd.y());
      *r++ = data->sqrt_Q[2] * WrappedDifference(psi - zd.z());
      if (p.use_assumed) {
        const Eigen::Vector3d& za = p.z_assumed[kk];
        *r++ = data->sqrt_F[0] * (x - za.x());
        *r++ = data->sqrt_F[1] * (y - za.y());
        *r++ = data->sqrt_F[2] * WrappedDifference(psi - za.z());
      }
      for (const UpperNeighbour& nb : p.neighbours) {
        const Eigen::Vector3d& zj = nb.trajectory[kk];
        *r++ = data->sqrt_G[0] * (x - zj.x() - nb.offset_difference.x());
        *r++ = data->sqrt_G[1] * (y - zj.y() - nb.offset_difference.y());
        *r++ = data->sqrt_G[2] * WrappedDifference(psi - zj.z());
      }
    }
    const Eigen::Vector3d& zt = p.z_des[o.np];
    *r++ = data->sqrt_terminal[0] * (x - zt.x());
    *r++ = data->sqrt_terminal[1] * (y - zt.y());
    *r++ = data->sqrt_terminal[2] * WrappedDifference(psi - zt.z());
    if (o.has_rate_term()) {
      // sqrt(W_D)(u(j) - u(j-1)), u(-1) the measured velocity.
      for (int a = 0; a < 3; ++a) *r++ = data->sqrt_rate[a] * (u[a] - p.u_prev[a]);
      for (int j = 1; j < NC; ++j) {
        for (int a = 0; a < 3; ++a) *r++ = data->sqrt_rate[a] * (u[3 * j + a] - u[3 * (j - 1) + a]);
      }
    }
    for (T* q = residual; q != r; ++q) {
      if (!std::isfinite(ScalarPart(*q))) return false;
    }
    return true;
  }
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

// One Ceres problem per structure (F term on/off, number of neighbours):
// a fleet step alternates between the leader (no neighbours) and followers
// (one or two), and rebuilding a problem costs more than solving it.
struct UpperStructure {
  bool use_assumed = false;
  int num_neighbours = 0;
  std::unique_ptr<internal::BoxedProblem> problem;
};

struct UpperLayerSolver::Impl {
  UpperData data;
  std::vector<UpperStructure> structures;
  ceres::Solver::Options solver_options;
  internal::BoxedProblem::Result result;

  UpperStructure& Get(const UpperLayerOptions& o, bool assumed, int neighbours) {
    for (UpperStructure& st : structures) {
      if (st.use_assumed == assumed && st.num_neighbours == neighbours) return st;
    }
    UpperStructure& st = structures.emplace_back();
    st.use_assumed = assumed;
    st.num_neighbours = neighbours;
    const int residuals = UpperResidualCount(o.np, o.nc, assumed, neighbours, o.has_rate_term());
    ceres::CostFunction* cost = internal::DispatchControlHorizon(o.nc, [&]<int NC>() {
      return static_cast<ceres::CostFunction*>(
          new ceres::AutoDiffCostFunction<UpperResidual<NC>, ceres::DYNAMIC, 3 * NC>(
              new UpperResidual<NC>{&data}, residuals));
    });
    std::vector<double> lo, hi;
    for (int k = 0; k < o.nc; ++k) {
      for (int a = 0; a < 3; ++a) {
        lo.push_back(o.input_min[a]);
        hi.push_back(o.input_max[a]);
      }
    }
    st.problem = std::make_unique<internal::BoxedProblem>(cost, lo, hi);
    return st;
  }
};

UpperLayerSolver::UpperLayerSolver(const UpperLayerOptions& options)
    : options_(options), impl_(std::make_unique<Impl>()) {
  impl_->data.options = &options_;
  impl_->data.sqrt_Q = options_.Q.cwiseSqrt();
  impl_->data.sqrt_R = options_.R.cwiseSqrt();
  impl_->data.sqrt_F = options_.F.cwiseSqrt();
  impl_->data.sqrt_G = options_.G.cwiseSqrt();
  impl_->data.sqrt_terminal = options_.terminal.cwiseSqrt();
  impl_->data.sqrt_rate = options_.rate.cwiseSqrt();
  impl_->solver_options =
      internal::LayerSolverOptions(options_.function_tolerance, options_.max_iterations);
}

UpperLayerSolver::~UpperLayerSolver() = default;

void UpperLayerSolver::Solve(const UpperLayerProblem& problem,
                             UpperLayerSolution* solution,
                             InjectedFault inject) {
  Impl& im = *impl_;
  // Building a structure's problem is a one-off set-up of the workspace, like
  // the constructor, and stays outside solve_us.
  UpperStructure& st =
      im.Get(options_, problem.use_assumed, static_cast<int>(problem.neighbours.size()));
  const auto t0 = std::chrono::steady_clock::now();
  im.data.problem = &problem;
  const int nc = options_.nc;
  double* x = st.problem->x();
  // BoxedProblem clamps the warm start into the box (Ceres rejects an
  // infeasible initial point).
  for (int k = 0; k < nc; ++k) {
    for (int a = 0; a < 3; ++a) x[3 * k + a] = problem.warm_start[k][a];
  }
  st.problem->Solve(im.solver_options, &im.result);

  solution->status = internal::StatusOf(im.result.termination);
  if (inject == InjectedFault::kFailure) solution->status = SolveStatus::kFailure;
  if (inject == InjectedFault::kNonFinite) x[0] = std::numeric_limits<double>::quiet_NaN();
  solution->iterations = im.result.iterations;
  solution->inputs.resize(nc);
  bool finite = true;
  for (int k = 0; k < nc; ++k) {
    solution->inputs[k] = Eigen::Vector3d(x[3 * k], x[3 * k + 1], x[3 * k + 2]);
    finite = finite && solution->inputs[k].allFinite();
  }
  if (!finite) solution->status = SolveStatus::kFailure;
  if (solution->status == SolveStatus::kFailure) {
    // Fall back on the warm start (the shifted previous plan), kept in bounds.
    for (int k = 0; k < nc; ++k) {
      solution->inputs[k] =
          problem.warm_start[k].cwiseMax(options_.input_min).cwiseMin(options_.input_max);
    }
  }
  UpperRollout(options_, problem.z0, problem.d_hat, solution->inputs, &solution->trajectory);
  solution->cost = solution->status == SolveStatus::kFailure
                       ? UpperCost(options_, problem, solution->inputs)
                       : im.result.cost;
  Eigen::Vector3d terminal = solution->trajectory[options_.np] - problem.z_des[options_.np];
  terminal.z() = WrapAngle(terminal.z());
  solution->terminal_residual = im.data.sqrt_terminal.cwiseProduct(terminal).norm();
  solution->solve_us = internal::MicrosecondsSince(t0);
}

}  // namespace usvdmpc
