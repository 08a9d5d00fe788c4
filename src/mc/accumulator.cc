#include "usvdmpc/mc/accumulator.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "usvdmpc/base/errors.h"

namespace usvdmpc {

using nlohmann::json;

const char* ToString(TrialStatus s) {
  switch (s) {
    case TrialStatus::kNotRun:
      return "not_run";
    case TrialStatus::kCompleted:
      return "completed";
    case TrialStatus::kInvalid:
      return "invalid";
    case TrialStatus::kFailed:
      return "failed";
  }
  return "?";
}

LayerTotals TotalsOf(const LayerSolveRecord& r) {
  LayerTotals t;
  t.solves = static_cast<long long>(r.solve_us.size());
  t.iterations = r.iterations;
  t.failures = r.failures;
  t.not_converged = r.not_converged;
  t.reference_solves = r.reference_solves;
  t.fallbacks = r.fallbacks;
  return t;
}

namespace {

// JSON has no NaN or infinity (SPEC §13): they are written as null.
json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json Rate(long long x, long long n) {
  return n > 0 ? json(static_cast<double>(x) / static_cast<double>(n)) : json(nullptr);
}
json RateInterval(long long x, long long n) {
  if (n <= 0) return nullptr;
  const auto ci = WilsonInterval(x, n);
  return json::array({ci[0], ci[1]});
}
json RateJson(long long x, long long n) {
  return {{"count", x}, {"rate", Rate(x, n)}, {"ci95", RateInterval(x, n)}};
}

// {mean, p50, p95, max}, nulls when empty.
json Stats(const IntHistogram& h) {
  if (h.count() == 0) return {{"mean", nullptr}, {"p50", nullptr}, {"p95", nullptr}, {"max", nullptr}};
  return {{"mean", Number(h.mean())},
          {"p50", Number(h.Percentile(0.5))},
          {"p95", Number(h.Percentile(0.95))},
          {"max", h.max()}};
}
json Stats(const LogHistogram& h) {
  return {{"mean", Number(h.mean())},
          {"p50", Number(h.Percentile(0.5))},
          {"p95", Number(h.Percentile(0.95))},
          {"max", Number(h.max())}};
}
json TimeStats(const LogHistogram& h) {
  return {{"count", h.count()},
          {"mean", Number(h.mean())},
          {"p50", Number(h.Percentile(0.50))},
          {"p95", Number(h.Percentile(0.95))},
          {"p99", Number(h.Percentile(0.99))},
          {"max", Number(h.max())}};
}

// --- state ------------------------------------------------------------------

json IntState(const IntHistogram& h) {
  json buckets = json::array();
  for (const auto& b : h.Buckets()) buckets.push_back(json::array({b[0], b[1]}));
  return {{"count", h.count()}, {"sum", h.sum()}, {"min", h.min()}, {"max", h.max()},
          {"buckets", buckets}};
}

// Sparse: [bucket, count] for the non-empty buckets only (errors spread over
// thousands of 1% buckets, most of them empty).
json LogState(const LogHistogram& h) {
  const LogScale& s = h.scale();
  json buckets = json::array();
  for (size_t i = 0; i < h.counts().size(); ++i) {
    if (h.counts()[i] > 0) buckets.push_back(json::array({h.first() + static_cast<int>(i), h.counts()[i]}));
  }
  return {{"scale", json::array({s.min, s.max, s.ratio, s.sum_unit})},
          {"count", h.count()},
          {"sum", h.sum().ToString()},
          {"min", h.count() ? json(h.min()) : json(0.0)},
          {"max", h.count() ? json(h.max()) : json(0.0)},
          {"buckets", buckets}};
}

class StateReader {
 public:
  StateReader(const std::string& source, std::string path) : source_(source), path_(std::move(path)) {}

  [[noreturn]] void Fail(const std::string& where, const std::string& what) const {
    throw InputError(source_, path_ + (where.empty() ? "" : "." + where), what);
  }

  const json& At(const json& v, const std::string& key, const std::string& where) const {
    if (!v.is_object() || !v.contains(key)) Fail(where, "missing \"" + key + "\"");
    return v[key];
  }

  long long Count(const json& v, const std::string& key, const std::string& where) const {
    const json& x = At(v, key, where);
    if (!x.is_number_integer() || x.get<long long>() < 0) {
      Fail(where.empty() ? key : where + "." + key, "expected a non-negative integer");
    }
    return x.get<long long>();
  }

  double Real(const json& v, const std::string& key, const std::string& where) const {
    const json& x = At(v, key, where);
    if (!x.is_number()) Fail(where.empty() ? key : where + "." + key, "expected a number");
    return x.get<double>();
  }

  std::string Text(const json& v, const std::string& key, const std::string& where) const {
    const json& x = At(v, key, where);
    if (!x.is_string()) Fail(where.empty() ? key : where + "." + key, "expected a string");
    return x.get<std::string>();
  }

  IntHistogram Int(const json& v, const std::string& where) const {
    IntHistogram h;
    std::vector<std::array<long long, 2>> buckets;
    const json& b = At(v, "buckets", where);
    if (!b.is_array()) Fail(where + ".buckets", "expected a list");
    for (const json& pair : b) {
      if (!pair.is_array() || pair.size() != 2 || !pair[0].is_number_integer() ||
          !pair[1].is_number_integer()) {
        Fail(where + ".buckets", "expected [value, count] pairs");
      }
      buckets.push_back({pair[0].get<long long>(), pair[1].get<long long>()});
    }
    if (!h.Restore(buckets, Count(v, "sum", where), Count(v, "min", where), Count(v, "max", where)) ||
        h.count() != Count(v, "count", where)) {
      Fail(where, "inconsistent histogram");
    }
    return h;
  }

  LogHistogram Log(const json& v, const LogScale& scale, const std::string& where) const {
    const json& s = At(v, "scale", where);
    if (!s.is_array() || s.size() != 4 || s[0] != scale.min || s[1] != scale.max ||
        s[2] != scale.ratio || s[3] != scale.sum_unit) {
      Fail(where + ".scale", "not this version's bins " +
                                 json::array({scale.min, scale.max, scale.ratio, scale.sum_unit})
                                     .dump());
    }
    const json& b = At(v, "buckets", where);
    if (!b.is_array()) Fail(where + ".buckets", "expected a list");
    std::vector<uint64_t> counts;
    long long first = 0, previous = -1;
    for (const json& pair : b) {
      if (!pair.is_array() || pair.size() != 2 || !pair[0].is_number_integer() ||
          !(pair[1].is_number_unsigned() || (pair[1].is_number_integer() && pair[1].get<long long>() > 0))) {
        Fail(where + ".buckets", "expected [bucket, count] pairs");
      }
      const long long bucket = pair[0].get<long long>();
      if (bucket <= previous || bucket < 0 || bucket > std::numeric_limits<int>::max()) {
        Fail(where + ".buckets", "buckets must be ascending non-negative integers");
      }
      if (counts.empty()) first = bucket;
      if (bucket - first > 100000) Fail(where + ".buckets", "bucket out of range");
      counts.resize(static_cast<size_t>(bucket - first) + 1, 0);
      counts.back() = pair[1].get<uint64_t>();
      previous = bucket;
    }
    LogHistogram h(scale);
    if (!h.Restore(static_cast<int>(first), std::move(counts), Text(v, "sum", where),
                   Real(v, "min", where), Real(v, "max", where)) ||
        h.count() != Count(v, "count", where)) {
      Fail(where, "inconsistent histogram");
    }
    return h;
  }

  FixedPointSum Sum(const json& v, const std::string& key, const std::string& where) const {
    FixedPointSum sum(kMicrosecondScale.sum_unit);
    if (!sum.FromString(Text(v, key, where))) Fail(where + "." + key, "expected a decimal integer");
    return sum;
  }

 private:
  const std::string& source_;
  std::string path_;
};

}  // namespace

CellAccumulator::CellAccumulator() = default;

void CellAccumulator::Add(const TrialRecord& r) {
  if (r.status == TrialStatus::kNotRun) return;
  if (r.status != TrialStatus::kCompleted) {
    ++(r.status == TrialStatus::kInvalid ? invalid_ : failed_);
    // The first few (lowest trial index) are enough to see what went wrong;
    // trials.jsonl has them all.
    errors_.push_back({r.trial, ToString(r.status), r.error});
    std::sort(errors_.begin(), errors_.end(), [](const Error& a, const Error& b) { return a.trial < b.trial; });
    if (errors_.size() > kErrorsKept) errors_.resize(kErrorsKept);
    return;
  }
  const TrialMetrics& m = r.metrics;
  ++completed_;
  successes_ += m.success ? 1 : 0;
  diverged_ += m.diverged ? 1 : 0;
  if (m.post_verification) {
    ++pv_trials_;
    false_alarm_trials_ += m.false_alarms > 0 ? 1 : 0;
    false_alarms_ += m.false_alarms;
  }
  isolated_trials_ += m.isolated_vessels > 0 ? 1 : 0;
  isolated_vessels_ += m.isolated_vessels;
  if (m.converged_step) {
    ++converged_trials_;
    converged_step_.Add(*m.converged_step);
    longest_excursion_.Add(m.longest_excursion());
  }
  excursion_trials_ += m.excursions.empty() ? 0 : 1;
  unrecovered_trials_ += m.unrecovered() ? 1 : 0;
  for (const FaultMetrics& f : m.faults) {
    if (!f.in_run) continue;  // starts after the last step: never injected
    ++faults_;
    if (m.post_verification) {
      ++pv_faults_;
      if (f.detected) {
        ++detected_;
        if (f.detection_delay) delay_.Add(*f.detection_delay);
      } else if (f.detected_late) {
        ++detected_late_;
        if (f.late_after_end) late_after_end_.Add(*f.late_after_end);
      }
    }
    if (f.onset) ++faults_out_of_band_;
    if (f.recovery_steps) {
      ++recovered_;
      recovery_.Add(*f.recovery_steps);
    }
    out_of_band_.Add(f.out_of_band_steps);
    fault_peak_.Add(f.peak_formation_error);
  }
  if (m.separation.min_distance) min_separation_.Add(*m.separation.min_distance);
  steps_below_safety_.Add(m.separation.steps_below_safety);
  collision_trials_ += m.separation.collision() ? 1 : 0;
  if (m.network) {
    ++network_trials_;
    messages_ += m.network->messages;
    lost_ += m.network->lost;
    delayed_ += m.network->delayed;
    stale_ += m.network->stale;
  }
  if (m.peak_formation_error) peak_.Add(*m.peak_formation_error);
  final_.Add(m.final_formation_error);
  rms_.Add(m.rms_formation_error);
  for (auto [layer, totals] : {std::pair{&upper_, &r.upper}, std::pair{&lower_, &r.lower}}) {
    layer->totals.solves += totals->solves;
    layer->totals.iterations += totals->iterations;
    layer->totals.failures += totals->failures;
    layer->totals.not_converged += totals->not_converged;
    layer->totals.reference_solves += totals->reference_solves;
    layer->totals.fallbacks += totals->fallbacks;
  }
}

void CellAccumulator::AddTiming(const TrialTiming& timing) {
  for (auto [layer, record] : {std::pair{&upper_, timing.upper}, std::pair{&lower_, timing.lower}}) {
    if (!record) continue;
    for (double us : record->solve_us) layer->wall_us.Add(us);
  }
  if (const StepTiming* steps = timing.steps) {
    for (double us : steps->cpu_us) clocks_.step_cpu_us.Add(us);
    for (double us : steps->preempted_us) clocks_.step_preempted_us.Add(us);
    clocks_.cpu_us.Add(steps->cpu_us_total);
    clocks_.wall_us.Add(steps->wall_us_total);
  }
}

void CellAccumulator::Merge(const CellAccumulator& o) {
  completed_ += o.completed_;
  invalid_ += o.invalid_;
  failed_ += o.failed_;
  successes_ += o.successes_;
  diverged_ += o.diverged_;
  pv_trials_ += o.pv_trials_;
  false_alarm_trials_ += o.false_alarm_trials_;
  false_alarms_ += o.false_alarms_;
  isolated_trials_ += o.isolated_trials_;
  isolated_vessels_ += o.isolated_vessels_;
  excursion_trials_ += o.excursion_trials_;
  unrecovered_trials_ += o.unrecovered_trials_;
  converged_trials_ += o.converged_trials_;
  faults_ += o.faults_;
  pv_faults_ += o.pv_faults_;
  detected_ += o.detected_;
  detected_late_ += o.detected_late_;
  faults_out_of_band_ += o.faults_out_of_band_;
  recovered_ += o.recovered_;
  delay_.Merge(o.delay_);
  late_after_end_.Merge(o.late_after_end_);
  recovery_.Merge(o.recovery_);
  out_of_band_.Merge(o.out_of_band_);
  longest_excursion_.Merge(o.longest_excursion_);
  converged_step_.Merge(o.converged_step_);
  peak_.Merge(o.peak_);
  final_.Merge(o.final_);
  rms_.Merge(o.rms_);
  fault_peak_.Merge(o.fault_peak_);
  collision_trials_ += o.collision_trials_;
  min_separation_.Merge(o.min_separation_);
  steps_below_safety_.Merge(o.steps_below_safety_);
  network_trials_ += o.network_trials_;
  messages_ += o.messages_;
  lost_ += o.lost_;
  delayed_ += o.delayed_;
  stale_ += o.stale_;
  for (auto [a, b] : {std::pair{&upper_, &o.upper_}, std::pair{&lower_, &o.lower_}}) {
    a->totals.solves += b->totals.solves;
    a->totals.iterations += b->totals.iterations;
    a->totals.failures += b->totals.failures;
    a->totals.not_converged += b->totals.not_converged;
    a->totals.reference_solves += b->totals.reference_solves;
    a->totals.fallbacks += b->totals.fallbacks;
    a->wall_us.Merge(b->wall_us);
  }
  clocks_.step_cpu_us.Merge(o.clocks_.step_cpu_us);
  clocks_.step_preempted_us.Merge(o.clocks_.step_preempted_us);
  clocks_.cpu_us.Merge(o.clocks_.cpu_us);
  clocks_.wall_us.Merge(o.clocks_.wall_us);
  errors_.insert(errors_.end(), o.errors_.begin(), o.errors_.end());
  std::sort(errors_.begin(), errors_.end(), [](const Error& a, const Error& b) { return a.trial < b.trial; });
  if (errors_.size() > kErrorsKept) errors_.resize(kErrorsKept);
}

CellAccumulator::Counts CellAccumulator::counts() const {
  return {completed_, successes_, pv_trials_, false_alarm_trials_,
          faults_,    pv_faults_, detected_,  detected_late_};
}

json CellAccumulator::State() const {
  const auto layer = [](const Layer& l) {
    json out = {{"solves", l.totals.solves},
                {"iterations", l.totals.iterations},
                {"failures", l.totals.failures},
                {"not_converged", l.totals.not_converged},
                {"wall_us", LogState(l.wall_us)}};
    AddBackendCounts(l.totals.reference_solves, l.totals.fallbacks, &out);
    return out;
  };
  json errors = json::array();
  for (const Error& e : errors_) {
    errors.push_back({{"trial", e.trial}, {"status", e.status}, {"message", e.message}});
  }
  json state = {{"counts",
           {{"completed", completed_},
            {"invalid", invalid_},
            {"failed", failed_},
            {"successes", successes_},
            {"diverged", diverged_},
            {"pv_trials", pv_trials_},
            {"false_alarm_trials", false_alarm_trials_},
            {"false_alarms", false_alarms_},
            {"isolated_trials", isolated_trials_},
            {"isolated_vessels", isolated_vessels_},
            {"excursion_trials", excursion_trials_},
            {"unrecovered_trials", unrecovered_trials_},
            {"converged_trials", converged_trials_},
            {"faults", faults_},
            {"pv_faults", pv_faults_},
            {"detected", detected_},
            {"detected_late", detected_late_},
            {"faults_out_of_band", faults_out_of_band_},
            {"recovered", recovered_}}},
          {"steps",
           {{"detection_delay", IntState(delay_)},
            {"late_after_end", IntState(late_after_end_)},
            {"recovery_steps", IntState(recovery_)},
            {"out_of_band_steps", IntState(out_of_band_)},
            {"longest_excursion", IntState(longest_excursion_)},
            {"converged_step", IntState(converged_step_)}}},
          {"formation_error",
           {{"peak", LogState(peak_)},
            {"final", LogState(final_)},
            {"rms", LogState(rms_)},
            {"fault_peak", LogState(fault_peak_)}}},
          {"separation",
           {{"collision_trials", collision_trials_},
            {"min_distance", LogState(min_separation_)},
            {"steps_below_safety", IntState(steps_below_safety_)}}},
          {"solver", {{"upper", layer(upper_)}, {"lower", layer(lower_)}}},
          {"timing",
           {{"step_cpu_us", LogState(clocks_.step_cpu_us)},
            {"step_preempted_us", LogState(clocks_.step_preempted_us)},
            {"cpu_us", clocks_.cpu_us.ToString()},
            {"wall_us", clocks_.wall_us.ToString()}}},
          {"errors", errors}};
  // Only cells with network conditions have it, so that other states read
  // as they did before.
  if (network_trials_ > 0) {
    state["network"] = {{"trials", network_trials_},
                        {"messages", messages_},
                        {"lost", lost_},
                        {"delayed", delayed_},
                        {"stale", stale_}};
  }
  return state;
}

CellAccumulator CellAccumulator::FromState(const json& state,
                                           const std::string& source,
                                           const std::string& path) {
  const StateReader r(source, path);
  CellAccumulator a;
  const json& c = r.At(state, "counts", "");
  a.completed_ = r.Count(c, "completed", "counts");
  a.invalid_ = r.Count(c, "invalid", "counts");
  a.failed_ = r.Count(c, "failed", "counts");
  a.successes_ = r.Count(c, "successes", "counts");
  a.diverged_ = r.Count(c, "diverged", "counts");
  a.pv_trials_ = r.Count(c, "pv_trials", "counts");
  a.false_alarm_trials_ = r.Count(c, "false_alarm_trials", "counts");
  a.false_alarms_ = r.Count(c, "false_alarms", "counts");
  a.isolated_trials_ = r.Count(c, "isolated_trials", "counts");
  a.isolated_vessels_ = r.Count(c, "isolated_vessels", "counts");
  a.excursion_trials_ = r.Count(c, "excursion_trials", "counts");
  a.unrecovered_trials_ = r.Count(c, "unrecovered_trials", "counts");
  a.converged_trials_ = r.Count(c, "converged_trials", "counts");
  a.faults_ = r.Count(c, "faults", "counts");
  a.pv_faults_ = r.Count(c, "pv_faults", "counts");
  a.detected_ = r.Count(c, "detected", "counts");
  a.detected_late_ = r.Count(c, "detected_late", "counts");
  a.faults_out_of_band_ = r.Count(c, "faults_out_of_band", "counts");
  a.recovered_ = r.Count(c, "recovered", "counts");
  const json& steps = r.At(state, "steps", "");
  a.delay_ = r.Int(r.At(steps, "detection_delay", "steps"), "steps.detection_delay");
  a.late_after_end_ = r.Int(r.At(steps, "late_after_end", "steps"), "steps.late_after_end");
  a.recovery_ = r.Int(r.At(steps, "recovery_steps", "steps"), "steps.recovery_steps");
  a.out_of_band_ = r.Int(r.At(steps, "out_of_band_steps", "steps"), "steps.out_of_band_steps");
  a.longest_excursion_ =
      r.Int(r.At(steps, "longest_excursion", "steps"), "steps.longest_excursion");
  a.converged_step_ = r.Int(r.At(steps, "converged_step", "steps"), "steps.converged_step");
  const json& e = r.At(state, "formation_error", "");
  a.peak_ = r.Log(r.At(e, "peak", "formation_error"), kLengthScale, "formation_error.peak");
  a.final_ = r.Log(r.At(e, "final", "formation_error"), kLengthScale, "formation_error.final");
  a.rms_ = r.Log(r.At(e, "rms", "formation_error"), kLengthScale, "formation_error.rms");
  a.fault_peak_ =
      r.Log(r.At(e, "fault_peak", "formation_error"), kLengthScale, "formation_error.fault_peak");
  // States written before collisions were measured have no separation.
  if (state.is_object() && state.contains("separation")) {
    const json& sep = state["separation"];
    a.collision_trials_ = r.Count(sep, "collision_trials", "separation");
    a.min_separation_ = r.Log(r.At(sep, "min_distance", "separation"), kLengthScale,
                              "separation.min_distance");
    a.steps_below_safety_ =
        r.Int(r.At(sep, "steps_below_safety", "separation"), "separation.steps_below_safety");
  }
  if (state.is_object() && state.contains("network")) {
    const json& net = state["network"];
    a.network_trials_ = r.Count(net, "trials", "network");
    a.messages_ = r.Count(net, "messages", "network");
    a.lost_ = r.Count(net, "lost", "network");
    a.delayed_ = r.Count(net, "delayed", "network");
    a.stale_ = r.Count(net, "stale", "network");
  }
  const json& solver = r.At(state, "solver", "");
  for (auto [layer, name] : {std::pair{&a.upper_, "upper"}, std::pair{&a.lower_, "lower"}}) {
    const std::string where = std::string("solver.") + name;
    const json& l = r.At(solver, name, "solver");
    layer->totals.solves = r.Count(l, "solves", where);
    layer->totals.iterations = r.Count(l, "iterations", where);
    layer->totals.failures = r.Count(l, "failures", where);
    layer->totals.not_converged = r.Count(l, "not_converged", where);
    if (l.contains("reference_solves")) {
      layer->totals.reference_solves = r.Count(l, "reference_solves", where);
      layer->totals.fallbacks = r.Count(l, "fallbacks", where);
    }
    layer->wall_us = r.Log(r.At(l, "wall_us", where), kMicrosecondScale, where + ".wall_us");
  }
  const json& timing = r.At(state, "timing", "");
  a.clocks_.step_cpu_us =
      r.Log(r.At(timing, "step_cpu_us", "timing"), kMicrosecondScale, "timing.step_cpu_us");
  a.clocks_.step_preempted_us = r.Log(r.At(timing, "step_preempted_us", "timing"),
                                      kMicrosecondScale, "timing.step_preempted_us");
  a.clocks_.cpu_us = r.Sum(timing, "cpu_us", "timing");
  a.clocks_.wall_us = r.Sum(timing, "wall_us", "timing");
  const json& errors = r.At(state, "errors", "");
  if (!errors.is_array()) r.Fail("errors", "expected a list");
  for (const json& x : errors) {
    a.errors_.push_back({r.Count(x, "trial", "errors"), r.Text(x, "status", "errors"),
                         r.Text(x, "message", "errors")});
  }
  return a;
}

json CellAccumulator::Statistics() const {
  // Detection counts only mean something for trials that run
  // post-verification (SPEC §11); without any, they are null.
  const bool pv = pv_trials_ > 0;
  const json null = nullptr;
  json detection = {
      {"faults", faults_},
      {"detected", pv ? json(detected_) : null},
      {"rate", pv ? Rate(detected_, pv_faults_) : null},
      {"ci95", pv ? RateInterval(detected_, pv_faults_) : null},
      // Seen only once the fault stopped: reported apart, never a detection.
      {"late", pv ? RateJson(detected_late_, pv_faults_) : json{{"count", nullptr}, {"rate", nullptr}, {"ci95", nullptr}}},
      {"delay_steps", Stats(delay_)},
      {"late_after_end_steps", Stats(late_after_end_)},
      {"false_alarm_trials", pv ? json(false_alarm_trials_) : null},
      {"false_alarm_rate", pv ? Rate(false_alarm_trials_, pv_trials_) : null},
      {"false_alarm_ci95", pv ? RateInterval(false_alarm_trials_, pv_trials_) : null},
      {"false_alarms", pv ? json(false_alarms_) : null}};
  json recovery = Stats(recovery_);
  recovery["recovered"] = recovered_;
  recovery["out_of_band"] = faults_out_of_band_;
  json excursions = {{"trials", excursion_trials_},
                     {"unrecovered_trials", unrecovered_trials_},
                     {"longest", Stats(longest_excursion_)}};
  json isolated = RateJson(isolated_trials_, completed_);
  isolated["vessels_mean"] = completed_ > 0 ? Number(static_cast<double>(isolated_vessels_) /
                                                     static_cast<double>(completed_))
                                            : null;
  const auto solver = [&](const Layer& l) {
    json out = {{"solves", l.totals.solves},
                {"failures", l.totals.failures},
                {"not_converged", l.totals.not_converged},
                {"mean_iterations", l.totals.solves > 0
                                        ? Number(static_cast<double>(l.totals.iterations) /
                                                 static_cast<double>(l.totals.solves))
                                        : null}};
    AddBackendCounts(l.totals.reference_solves, l.totals.fallbacks, &out);
    if (l.totals.reference_solves > 0) {
      out["fallback_rate"] = Rate(l.totals.fallbacks, l.totals.reference_solves);
    }
    return out;
  };
  const double wall = clocks_.wall_us.value(), busy = clocks_.cpu_us.value();
  const json cpu = {
      {"per_step", TimeStats(clocks_.step_cpu_us)},
      {"preempted_us_per_step", TimeStats(clocks_.step_preempted_us)},
      {"preempted_fraction", wall > 0 ? Number(std::max(0.0, wall - busy) / wall) : null}};
  json out = {{"trials", completed_},
              {"invalid_trials", invalid_},
              {"failed_trials", failed_},
              {"success", RateJson(successes_, completed_)},
              {"detection", detection},
              {"recovery_steps", recovery},
              {"out_of_band_steps", Stats(out_of_band_)},
              {"excursions", excursions},
              {"isolated", isolated},
              {"converged_step", Stats(converged_step_)},
              {"formation_error",
               {{"peak", Stats(peak_)},
                {"final", Stats(final_)},
                {"rms", Stats(rms_)},
                {"fault_peak", Stats(fault_peak_)}}},
              {"separation",
               {{"min_distance",
                 {{"min", Number(min_separation_.min())},
                  {"p05", Number(min_separation_.Percentile(0.05))},
                  {"p50", Number(min_separation_.Percentile(0.5))},
                  {"mean", Number(min_separation_.mean())}}},
                {"collision", RateJson(collision_trials_, completed_)},
                {"steps_below_safety", Stats(steps_below_safety_)}}},
              {"solve_time_us", {{"upper", TimeStats(upper_.wall_us)}, {"lower", TimeStats(lower_.wall_us)}}},
              {"cpu_time_us", cpu},
              {"solver", {{"upper", solver(upper_)}, {"lower", solver(lower_)}}},
              {"diverged", diverged_}};
  if (network_trials_ > 0) {
    // Rates per message handed to the channel (TrialMetrics::network).
    const auto per_message = [&](long long k) {
      return messages_ > 0 ? Number(static_cast<double>(k) / static_cast<double>(messages_)) : null;
    };
    out["network"] = {{"trials", network_trials_},
                      {"messages", messages_},
                      {"lost", lost_},
                      {"lost_rate", per_message(lost_)},
                      {"delayed", delayed_},
                      {"delayed_rate", per_message(delayed_)},
                      {"stale", stale_}};
  }
  if (!errors_.empty()) {
    json errors = json::array();
    for (const Error& e : errors_) {
      errors.push_back({{"trial", e.trial}, {"status", e.status}, {"message", e.message}});
    }
    out["errors"] = errors;
  }
  return out;
}

}  // namespace usvdmpc
