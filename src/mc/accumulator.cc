#include "usvdmpc/mc/accumulator.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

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
      if (bucket - first > LogScale::kMaxBuckets) Fail(where + ".buckets", "bucket out of range");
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

  FixedPointSum Sum(const json& v, const std::string& key, const std::string& where,
                    double unit) const {
    FixedPointSum sum(unit);
    if (!sum.FromString(Text(v, key, where))) Fail(where + "." + key, "expected a decimal integer");
    return sum;
  }

 private:
  const std::string& source_;
  std::string path_;
};

}  // namespace

void CellAccumulatorOptions::Validate() const {
  if (errors_kept < 0 || errors_kept > kMaxErrorsKept) {
    throw std::invalid_argument("CellAccumulatorOptions.errors_kept: must be in [0, " +
                                std::to_string(kMaxErrorsKept) + "], got " +
                                std::to_string(errors_kept));
  }
}

// The lists of accumulator.h as member pointers: what Merge, State and
// FromState iterate over.
struct CellAccumulator::Table {
  template <typename T>
  struct Row {
    const char* section;
    const char* key;
    T CellAccumulator::*member;
  };
  struct LogRow {
    const char* section;
    const char* key;
    LogHistogram CellAccumulator::*member;
    LogScale scale;
  };
  struct SumRow {
    const char* section;
    const char* key;
    FixedPointSum CellAccumulator::*member;
    double unit;
  };
  struct TotalsRow {
    const char* key;
    long long LayerTotals::*member;
    bool backend;  // written when the `reference` backend ran, read when present
  };
  struct LayerRow {
    const char* key;
    Layer CellAccumulator::*member;
  };

  static constexpr Row<long long> kCounts[] = {
#define USVDMPC_ROW(member, section, key) {section, key, &CellAccumulator::member},
      USVDMPC_CELL_COUNTS(USVDMPC_ROW)
#undef USVDMPC_ROW
  };
  static constexpr Row<IntHistogram> kSteps[] = {
#define USVDMPC_ROW(member, section, key) {section, key, &CellAccumulator::member},
      USVDMPC_CELL_STEP_HISTOGRAMS(USVDMPC_ROW)
#undef USVDMPC_ROW
  };
  static constexpr LogRow kLogs[] = {
#define USVDMPC_ROW(member, section, key, scale) {section, key, &CellAccumulator::member, scale},
      USVDMPC_CELL_LOG_HISTOGRAMS(USVDMPC_ROW)
#undef USVDMPC_ROW
  };
  static constexpr SumRow kSums[] = {
#define USVDMPC_ROW(member, section, key, unit) {section, key, &CellAccumulator::member, unit},
      USVDMPC_CELL_SUMS(USVDMPC_ROW)
#undef USVDMPC_ROW
  };
  static constexpr TotalsRow kTotals[] = {
#define USVDMPC_ROW(field, backend) {#field, &LayerTotals::field, backend},
      USVDMPC_LAYER_TOTALS(USVDMPC_ROW)
#undef USVDMPC_ROW
  };
  static constexpr LayerRow kLayers[] = {{"upper", &CellAccumulator::upper_},
                                         {"lower", &CellAccumulator::lower_}};
  static constexpr const char* kSolverSection = "solver";
  // Sections a state may lack: states written before collisions were
  // measured have no separation, and only cells with network conditions
  // have network (written only then, so that other states read as they did
  // before).
  static bool Optional(const std::string& section) {
    return section == "separation" || section == "network";
  }
};

CellAccumulator::CellAccumulator() = default;

CellAccumulator::CellAccumulator(const CellAccumulatorOptions& options) : options_(options) {
  options_.Validate();
}

void CellAccumulator::KeepErrors() {
  // The first few (lowest trial index) are enough to see what went wrong;
  // trials.jsonl has them all.
  std::sort(errors_.begin(), errors_.end(), [](const Error& a, const Error& b) { return a.trial < b.trial; });
  if (errors_.size() > static_cast<size_t>(options_.errors_kept)) {
    errors_.resize(static_cast<size_t>(options_.errors_kept));
  }
}

void CellAccumulator::Add(const TrialRecord& r) {
  if (r.status == TrialStatus::kNotRun) return;
  if (r.status != TrialStatus::kCompleted) {
    ++(r.status == TrialStatus::kInvalid ? invalid_ : failed_);
    errors_.push_back({r.trial, ToString(r.status), r.error});
    KeepErrors();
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
    for (const auto& row : Table::kTotals) layer->totals.*row.member += totals->*row.member;
  }
}

void CellAccumulator::AddTiming(const TrialTiming& timing) {
  for (auto [layer, record] : {std::pair{&upper_, timing.upper}, std::pair{&lower_, timing.lower}}) {
    if (!record) continue;
    for (double us : record->solve_us) layer->wall_us.Add(us);
  }
  if (const StepTiming* steps = timing.steps) {
    for (double us : steps->cpu_us) step_cpu_us_.Add(us);
    for (double us : steps->preempted_us) step_preempted_us_.Add(us);
    cpu_us_.Add(steps->cpu_us_total);
    wall_us_.Add(steps->wall_us_total);
  }
}

void CellAccumulator::Merge(const CellAccumulator& o) {
  for (const auto& row : Table::kCounts) this->*row.member += o.*row.member;
  for (const auto& row : Table::kSteps) (this->*row.member).Merge(o.*row.member);
  for (const auto& row : Table::kLogs) (this->*row.member).Merge(o.*row.member);
  for (const auto& row : Table::kSums) (this->*row.member).Merge(o.*row.member);
  for (const auto& layer : Table::kLayers) {
    Layer& a = this->*layer.member;
    const Layer& b = o.*layer.member;
    for (const auto& row : Table::kTotals) a.totals.*row.member += b.totals.*row.member;
    a.wall_us.Merge(b.wall_us);
  }
  errors_.insert(errors_.end(), o.errors_.begin(), o.errors_.end());
  KeepErrors();
}

CellAccumulator::Counts CellAccumulator::counts() const {
  return {completed_, successes_, pv_trials_, false_alarm_trials_,
          faults_,    pv_faults_, detected_,  detected_late_};
}

std::vector<CellAccumulator::StateField> CellAccumulator::StateFields() {
  std::vector<StateField> out;
  const auto add = [&](const std::string& section, const std::string& key, FieldKind kind) {
    out.push_back({"/" + section + "/" + key, kind});
  };
  for (const auto& row : Table::kCounts) add(row.section, row.key, FieldKind::kCount);
  for (const auto& row : Table::kSteps) add(row.section, row.key, FieldKind::kStepHistogram);
  for (const auto& row : Table::kLogs) add(row.section, row.key, FieldKind::kLogHistogram);
  for (const auto& row : Table::kSums) add(row.section, row.key, FieldKind::kSum);
  for (const auto& layer : Table::kLayers) {
    const std::string section = std::string(Table::kSolverSection) + "/" + layer.key;
    for (const auto& row : Table::kTotals) add(section, row.key, FieldKind::kCount);
    add(section, "wall_us", FieldKind::kLogHistogram);
  }
  return out;
}

json CellAccumulator::State() const {
  json state = json::object();
  for (const auto& row : Table::kCounts) state[row.section][row.key] = this->*row.member;
  for (const auto& row : Table::kSteps) state[row.section][row.key] = IntState(this->*row.member);
  for (const auto& row : Table::kLogs) state[row.section][row.key] = LogState(this->*row.member);
  for (const auto& row : Table::kSums) state[row.section][row.key] = (this->*row.member).ToString();
  for (const auto& layer : Table::kLayers) {
    const Layer& l = this->*layer.member;
    json out = {{"wall_us", LogState(l.wall_us)}};
    for (const auto& row : Table::kTotals) {
      if (!row.backend || l.totals.reference_solves > 0) out[row.key] = l.totals.*row.member;
    }
    state[Table::kSolverSection][layer.key] = out;
  }
  if (network_trials_ == 0) state.erase("network");
  json errors = json::array();
  for (const Error& e : errors_) {
    errors.push_back({{"trial", e.trial}, {"status", e.status}, {"message", e.message}});
  }
  state["errors"] = errors;
  return state;
}

CellAccumulator CellAccumulator::FromState(const json& state,
                                           const std::string& source,
                                           const std::string& path) {
  const StateReader r(source, path);
  CellAccumulator a;
  // The section a row reads from; null for an optional section the state
  // does not have.
  const auto section = [&](const std::string& name) -> const json* {
    if (Table::Optional(name) && !(state.is_object() && state.contains(name))) return nullptr;
    return &r.At(state, name, "");
  };
  for (const auto& row : Table::kCounts) {
    if (const json* s = section(row.section)) a.*row.member = r.Count(*s, row.key, row.section);
  }
  for (const auto& row : Table::kSteps) {
    if (const json* s = section(row.section)) {
      a.*row.member = r.Int(r.At(*s, row.key, row.section), std::string(row.section) + "." + row.key);
    }
  }
  for (const auto& row : Table::kLogs) {
    if (const json* s = section(row.section)) {
      a.*row.member = r.Log(r.At(*s, row.key, row.section), row.scale,
                            std::string(row.section) + "." + row.key);
    }
  }
  for (const auto& row : Table::kSums) {
    if (const json* s = section(row.section)) {
      a.*row.member = r.Sum(*s, row.key, row.section, row.unit);
    }
  }
  const json& solver = r.At(state, Table::kSolverSection, "");
  for (const auto& layer : Table::kLayers) {
    const std::string where = std::string(Table::kSolverSection) + "." + layer.key;
    const json& l = r.At(solver, layer.key, Table::kSolverSection);
    Layer& out = a.*layer.member;
    for (const auto& row : Table::kTotals) {
      if (!row.backend || l.contains("reference_solves")) {
        out.totals.*row.member = r.Count(l, row.key, where);
      }
    }
    out.wall_us = r.Log(r.At(l, "wall_us", where), kMicrosecondScale, where + ".wall_us");
  }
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
  const double wall = wall_us_.value(), busy = cpu_us_.value();
  const json cpu = {
      {"per_step", TimeStats(step_cpu_us_)},
      {"preempted_us_per_step", TimeStats(step_preempted_us_)},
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
