// The checks of an options struct or a value built in code: one rule per
// field, the first broken one reported as
//   "<Struct>.<field> = <value>: <the allowed range>"
// (the layers' options, layer_types.cc; a Scenario's runnability,
// sim/trial_checks.cc). Internal: not installed.
#pragma once

#include <cmath>
#include <sstream>
#include <string>

namespace usvdmpc::internal {

class FieldCheck {
 public:
  // `error` may be null: then only ok() says whether every rule held.
  FieldCheck(const char* type, std::string* error) : type_(type), error_(error) {}

  bool ok() const { return ok_; }

  template <typename Value>
  void Require(bool holds, const std::string& field, const Value& value, const std::string& rule) {
    if (holds || !ok_) return;
    ok_ = false;
    if (error_ == nullptr) return;
    std::ostringstream message;
    message << type_ << "." << field << " = " << value << ": " << rule;
    *error_ = message.str();
  }

  void Positive(const std::string& field, double value) {
    Require(std::isfinite(value) && value > 0.0, field, value, "must be finite and > 0");
  }

  void NonNegative(const std::string& field, double value) {
    Require(std::isfinite(value) && value >= 0.0, field, value, "must be finite and >= 0");
  }

  // 1 <= value <= max (`max_name` the constant it comes from).
  void InRange(const std::string& field, int value, int max, const char* max_name) {
    Require(value >= 1 && value <= max, field, value,
            "must be in 1.." + std::to_string(max) + " (" + max_name + ")");
  }

 private:
  const char* type_;
  std::string* error_;
  bool ok_ = true;
};

}  // namespace usvdmpc::internal
