// The checks of the layers' options (layer_types.h, reference_solver.h): one
// rule per field, the first broken one reported as
//   "<Struct>.<field> = <value>: <the allowed range>".
#include "usvdmpc/layers/layer_types.h"

#include <cmath>
#include <sstream>
#include <string>

#include <Eigen/Core>

#include "base/field_check.h"
#include "layers/options_check.h"
#include "usvdmpc/layers/limits.h"
#include "usvdmpc/layers/reference_solver.h"

namespace usvdmpc {

const char* ToString(SolveStatus s) {
  switch (s) {
    case SolveStatus::kConverged:
      return "converged";
    case SolveStatus::kNoConvergence:
      return "no_convergence";
    case SolveStatus::kFailure:
      return "failure";
  }
  return "unknown";
}

namespace {

// The layers' rules on top of the generic ones.
class FieldCheck : public internal::FieldCheck {
 public:
  using internal::FieldCheck::FieldCheck;

  // The control horizon: in 1..kMaxControlHorizon and at most np.
  void ControlHorizon(int nc, int np) {
    Require(nc >= 1 && nc <= kMaxControlHorizon && nc <= np, "nc", nc,
            "must be in 1.." + std::to_string(kMaxControlHorizon) +
                " (kMaxControlHorizon) and <= np (" + std::to_string(np) + ")");
  }

  // A diagonal weight: every entry finite and >= 0.
  template <typename Vector>
  void Weight(const char* field, const Vector& w) {
    for (int a = 0; a < w.size(); ++a) NonNegative(Indexed(field, a).c_str(), w[a]);
  }

  // A box: both ends finite, min <= max entry by entry.
  template <typename Vector>
  void Box(const Vector& lo, const Vector& hi) {
    for (int a = 0; a < lo.size(); ++a) {
      Require(std::isfinite(lo[a]), Indexed("input_min", a), lo[a], "must be finite");
      Require(std::isfinite(hi[a]), Indexed("input_max", a), hi[a], "must be finite");
      std::ostringstream rule;
      rule << "must be <= " << Indexed("input_max", a) << " (" << hi[a] << ")";
      Require(lo[a] <= hi[a], Indexed("input_min", a), lo[a], rule.str());
    }
  }

  void Iterations(const char* field, int value) {
    Require(value >= 0, field, value, "must be >= 0");
  }

  void Backend(SolverBackend solver) {
    Require(solver == SolverBackend::kCeres || solver == SolverBackend::kReference, "solver",
            static_cast<int>(solver), "must be kCeres or kReference");
  }

 private:
  static std::string Indexed(const char* field, int a) {
    return std::string(field) + "[" + std::to_string(a) + "]";
  }
};

}  // namespace

bool UpperLayerOptions::IsValid(std::string* error) const {
  FieldCheck check("UpperLayerOptions", error);
  check.Positive("dt_s", dt_s);
  check.InRange("np", np, kMaxHorizon, "kMaxHorizon");
  check.ControlHorizon(nc, np);
  check.Weight("Q", Q);
  check.Weight("R", R);
  check.Weight("F", F);
  check.Weight("G", G);
  check.Weight("terminal", terminal);
  check.Weight("rate", rate);
  check.Box(input_min, input_max);
  check.NonNegative("function_tolerance", function_tolerance);
  check.Iterations("max_iterations", max_iterations);
  check.Backend(solver);
  return check.ok();
}

bool LowerLayerOptions::IsValid(std::string* error) const {
  FieldCheck check("LowerLayerOptions", error);
  check.Positive("dt_s", dt_s);
  check.Require(prediction_substeps >= 1, "prediction_substeps", prediction_substeps,
                "must be >= 1");
  check.InRange("np", np, kMaxHorizon, "kMaxHorizon");
  check.ControlHorizon(nc, np);
  check.Weight("Q", Q);
  check.Weight("R", R);
  check.Box(input_min, input_max);
  check.NonNegative("function_tolerance", function_tolerance);
  check.Iterations("max_iterations", max_iterations);
  check.Backend(solver);
  return check.ok();
}

bool ReferenceSolverSettings::IsValid(std::string* error) const {
  FieldCheck check("ReferenceSolverSettings", error);
  check.Iterations("max_iterations", max_iterations);
  check.NonNegative("relative_decrease_tolerance", relative_decrease_tolerance);
  check.NonNegative("projected_gradient_tolerance", projected_gradient_tolerance);
  return check.ok();
}

namespace internal {

const VesselModel& ValidatedModel(const VesselModel& model, const char* who) {
  if (!model.M_inv.allFinite() || model.M_inv.isZero(0.0) || !model.B.allFinite()) {
    throw std::invalid_argument(std::string(who) +
                                ": VesselModel.M_inv and B must be finite and M_inv not zero "
                                "(VesselModel::Finalize)");
  }
  return model;
}

}  // namespace internal

}  // namespace usvdmpc
