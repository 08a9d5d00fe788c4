#include "layers/layer_common.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <stdexcept>
#include <string>

namespace usvdmpc::internal {

namespace {

// Passes of the outer active set. A pass only pins coordinates that Ceres'
// projection left on a bound or releases held ones; on the recorded paper
// problems one pass settles nearly every solve, and the start-up transients
// at N_p = 20 (saturated inputs over a 40 s prediction) took up to four.
constexpr int kMaxActiveSetPasses = 6;
// Passes cut short by a coordinate arriving at a bound (BoxedProblem), on
// top of those; afterwards passes run to Ceres' own end.
constexpr int kMaxArrivals = 16;

}  // namespace

ceres::Solver::Options LayerSolverOptions(double function_tolerance, int max_iterations) {
  // Each choice below was measured on the recorded paper problems
  // (bench/README.md has the before/after figures).
  ceres::Solver::Options o;
  o.minimizer_type = ceres::TRUST_REGION;
  // Levenberg-Marquardt; Powell's dogleg was measured too: 8% fewer
  // instructions on the upper layer at N_p = 5 but 4% more iterations on the
  // lower, and on tightly bounded upper problems it stopped 2e-6 (relative)
  // above the reference optimum (tests/layer_optimum_test.cc).
  o.trust_region_strategy_type = ceres::LEVENBERG_MARQUARDT;
  // The normal equations of a 3 N_c (upper) or 2 N_c (lower) column
  // Jacobian are tiny and well conditioned after Jacobi scaling; forming
  // J^T J and a Cholesky factor costs less than a QR of the tall J.
  o.linear_solver_type = ceres::DENSE_NORMAL_CHOLESKY;
  o.dense_linear_algebra_library_type = ceres::EIGEN;
  // Ceres runs a projected Armijo line search after every step of a
  // bounded problem; with the default cubic interpolation each trial point
  // costs a full autodiff Jacobian, and with a coordinate pinned outside the
  // box the search fails its 20 trials and keeps the step anyway (measured:
  // 101 line-search Jacobians in an 8-iteration lower solve). With the
  // active set of BoxedProblem nothing binding is left for it to do. Cut to
  // one trial it could not change the step either (Armijo at step 1: taken
  // as it is, or "failed" and the step kept, in Ceres 2.1's
  // ArmijoLineSearch::DoSearch), yet cost a residual evaluation, a heap-
  // allocated LineSearch and its clock reads per iteration (19 % of a lower
  // solve at N_p 5, callgrind). Zero, allowed for TRUST_REGION, skips it:
  // every step, and so every number, is the same.
  o.line_search_interpolation_type = ceres::QUADRATIC;
  o.max_num_line_search_step_size_iterations = 0;
  o.function_tolerance = function_tolerance;
  o.max_num_iterations = max_iterations;
  o.num_threads = 1;
  o.logging_type = ceres::SILENT;
  o.minimizer_progress_to_stdout = false;
  return o;
}

SolveStatus StatusOf(ceres::TerminationType termination) {
  switch (termination) {
    case ceres::CONVERGENCE:
      return SolveStatus::kConverged;
    case ceres::NO_CONVERGENCE:
      return SolveStatus::kNoConvergence;
    default:
      return SolveStatus::kFailure;
  }
}

// The caller's cost as Ceres sees it: the Jacobian columns of the held
// coordinates zeroed (the class comment). At each Jacobian evaluation it
// also notes which free coordinates are pinned there (at a bound, with the
// gradient J^T r pointing out of the box), for Arrival; only coordinates at
// a bound need their gradient component, so an interior point costs nothing.
class BoxedProblem::HeldColumns final : public ceres::CostFunction {
 public:
  HeldColumns(const ceres::CostFunction* cost, BoxedProblem* owner) : cost_(cost), owner_(owner) {
    set_num_residuals(cost->num_residuals());
    *mutable_parameter_block_sizes() = cost->parameter_block_sizes();
  }

  bool Evaluate(double const* const* parameters,
                double* residuals,
                double** jacobians) const override {
    if (!cost_->Evaluate(parameters, residuals, jacobians)) return false;
    if (jacobians == nullptr || jacobians[0] == nullptr) return true;
    BoxedProblem& o = *owner_;
    const double* x = parameters[0];
    const double* jac = jacobians[0];
    const int n = o.n_;
    const int m = o.m_;
    uint64_t pinned = 0;
    for (int j = 0; j < n; ++j) {
      if ((o.held_ >> j & 1) || (x[j] > o.lo_[j] && x[j] < o.hi_[j])) continue;
      double g = 0.0;
      for (int i = 0; i < m; ++i) g += jac[static_cast<size_t>(i) * n + j] * residuals[i];
      if (o.Pinned(j, x[j], g)) pinned |= uint64_t{1} << j;
    }
    o.pinned_ = pinned;
    if (o.held_ == 0) return true;
    for (int i = 0; i < m; ++i) {
      double* row = jacobians[0] + static_cast<size_t>(i) * n;
      for (uint64_t rest = o.held_; rest != 0; rest &= rest - 1) {
        row[std::countr_zero(rest)] = 0.0;
      }
    }
    return true;
  }

 private:
  const ceres::CostFunction* cost_;
  BoxedProblem* owner_;
};

BoxedProblem::BoxedProblem(ceres::CostFunction* cost,
                           const std::vector<double>& lo,
                           const std::vector<double>& hi,
                           const ceres::Solver::Options& options)
    : n_(static_cast<int>(lo.size())),
      m_(cost->num_residuals()),
      x_(lo.size(), 0.0),
      lo_(lo),
      hi_(hi),
      r_(static_cast<size_t>(m_)),
      jacobian_(static_cast<size_t>(m_) * lo.size()),
      g_(lo.size()),
      cost_(cost),
      options_(options) {
  options_.callbacks.push_back(&arrival_);
  arrival_.owner = this;
  if (n_ > kMaxVariables || cost->parameter_block_sizes().size() != 1 ||
      cost->parameter_block_sizes()[0] != n_ || hi.size() != lo.size()) {
    throw std::invalid_argument("BoxedProblem: one parameter block of at most " +
                                std::to_string(kMaxVariables) + " values");
  }
  problem_ = std::make_unique<ceres::Problem>();
  problem_->AddResidualBlock(new HeldColumns(cost, this), nullptr, x_.data());
  for (int i = 0; i < n_; ++i) {
    // Ceres 2.1 refuses lower == upper: such a coordinate is held constant
    // (always in the mask) instead of bounded.
    if (lo_[i] == hi_[i]) {
      fixed_ |= uint64_t{1} << i;
      continue;
    }
    problem_->SetParameterLowerBound(x_.data(), i, lo_[i]);
    problem_->SetParameterUpperBound(x_.data(), i, hi_[i]);
  }
}

bool BoxedProblem::Linearize() {
  const double* parameters[] = {x_.data()};
  double* jacobians[] = {jacobian_.data()};
  if (!cost_->Evaluate(parameters, r_.data(), jacobians)) return false;
  for (int j = 0; j < n_; ++j) g_[j] = 0.0;
  for (int i = 0; i < m_; ++i) {
    const double* row = &jacobian_[static_cast<size_t>(i) * n_];
    for (int j = 0; j < n_; ++j) g_[j] += row[j] * r_[i];
  }
  for (int j = 0; j < n_; ++j) {
    if (!std::isfinite(g_[j])) return false;
  }
  return true;
}

bool BoxedProblem::Pinned(int i, double x, double g) const {
  return (x <= lo_[i] && g > 0.0) || (x >= hi_[i] && g < 0.0);
}

uint64_t BoxedProblem::ActiveMask() const {
  uint64_t mask = fixed_;
  for (int i = 0; i < n_; ++i) {
    if (Pinned(i, x_[i], g_[i])) mask |= uint64_t{1} << i;
  }
  return mask;
}

bool BoxedProblem::AnyAtBound() const {
  for (int i = 0; i < n_; ++i) {
    if (fixed_ >> i & 1) continue;
    if (x_[i] <= lo_[i] || x_[i] >= hi_[i]) return true;
  }
  return false;
}

ceres::CallbackReturnType BoxedProblem::Arrival::operator()(const ceres::IterationSummary& s) {
  // After a successful step Ceres has linearized at the new iterate, where
  // HeldColumns took note of the pinned coordinates (none before it has).
  if (!enabled || !s.step_is_successful || s.iteration == 0 || owner->pinned_ == 0) {
    return ceres::SOLVER_CONTINUE;
  }
  fired = true;
  return ceres::SOLVER_TERMINATE_SUCCESSFULLY;
}

void BoxedProblem::Solve(Result* result) {
  for (int i = 0; i < n_; ++i) x_[i] = std::clamp(x_[i], lo_[i], hi_[i]);
  *result = Result();
  result->termination = ceres::CONVERGENCE;
  const uint64_t all = n_ == 64 ? ~uint64_t{0} : (uint64_t{1} << n_) - 1;
  // A(x) holds only coordinates at a bound: in the interior (the usual
  // upper-layer case) it is empty without evaluating the gradient.
  uint64_t mask = fixed_;
  // Not finite at the warm start: no active set, Ceres reports the failure.
  if (AnyAtBound() && Linearize()) mask = ActiveMask();
  int changes = 0;  // passes that ended with another held set
  while (true) {
    if (mask == all) {
      // Every coordinate pinned outward or fixed: x is a KKT point already
      // (its residuals are evaluated here when nothing else did).
      if (mask == fixed_ && !Linearize()) {
        result->termination = ceres::FAILURE;
        break;
      }
      double cost = 0.0;
      for (double r : r_) cost += r * r;
      result->cost = cost;
      break;
    }
    held_ = mask;
    arrival_.enabled = result->arrivals < kMaxArrivals;
    arrival_.fired = false;
    pinned_ = 0;
    ceres::Solve(options_, problem_.get(), &summary_);
    ++result->passes;
    result->iterations += summary_.num_successful_steps + summary_.num_unsuccessful_steps;
    const bool arrived = arrival_.fired && summary_.termination_type == ceres::USER_SUCCESS;
    result->termination = arrived ? ceres::CONVERGENCE : summary_.termination_type;
    result->cost = 2.0 * summary_.final_cost;
    if (summary_.termination_type == ceres::FAILURE) break;
    if (mask == fixed_ && !AnyAtBound()) break;  // A(x) is empty, as held
    if (!Linearize()) {
      result->termination = ceres::FAILURE;
      break;
    }
    const uint64_t next = ActiveMask();
    if (arrived) {
      // Cut short: go on from here with the held set decided again (the
      // same one, if the arrived coordinate is not pinned outward).
      ++result->arrivals;
      mask = next;
      continue;
    }
    if (next == mask) break;
    mask = next;
    if (++changes == kMaxActiveSetPasses) {
      result->termination = ceres::NO_CONVERGENCE;
      break;
    }
  }
}

}  // namespace usvdmpc::internal
