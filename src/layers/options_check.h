// What the layers' constructors share to check their inputs: the options
// (their IsValid, layer_types.h and reference_solver.h) and the vessel model
// the lower layer predicts with.
#pragma once

#include <stdexcept>
#include <string>

#include "usvdmpc/model/vessel.h"

namespace usvdmpc::internal {

// `options`, or std::invalid_argument with its IsValid message.
template <typename Options>
const Options& Validated(const Options& options) {
  std::string error;
  if (!options.IsValid(&error)) throw std::invalid_argument(error);
  return options;
}

// `model`, or std::invalid_argument naming `who` when its derived matrices
// are not usable (VesselModel::Finalize not called, or not finite).
const VesselModel& ValidatedModel(const VesselModel& model, const char* who);

}  // namespace usvdmpc::internal
