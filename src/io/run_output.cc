#include "usvdmpc/io/run_output.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/model/vessel_id.h"

namespace usvdmpc {

namespace {

using nlohmann::json;

// JSON has no NaN or infinity: such numbers are written as null.
json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

template <typename T>
json Optional(const std::optional<T>& x) {
  return x ? json(*x) : json(nullptr);
}

json Vec(const Eigen::Vector3d& v) { return json::array({Number(v[0]), Number(v[1]), Number(v[2])}); }
json Vec(const Eigen::Vector2d& v) { return json::array({Number(v[0]), Number(v[1])}); }

// The run document's events carry SPEC's 1-based vessel ids; the trial's
// records are 0-based (model/vessel_id.h).
json EventJson(const Event& e) {
  json j = {{"type", ToString(e.type)}, {"step", e.step}};
  if (e.fault >= 0) j["fault"] = e.fault;
  if (e.type == EventType::kLinkDeclaredFailed) {
    j["sender"] = VesselId(e.sender);
    j["receiver"] = VesselId(e.receiver);
    j["residual"] = Number(e.residual);
    j["statistic"] = Number(e.statistic);
  } else if (e.type == EventType::kBackupActivated) {
    j["sender"] = VesselId(e.sender);
    j["receiver"] = VesselId(e.receiver);
  } else if (e.type == EventType::kIsolated) {
    j["vessel"] = VesselId(e.vessel);
  } else if (e.type == EventType::kSolverFailure) {
    j["vessel"] = VesselId(e.vessel);
    j["layer"] = ToString(e.layer);
  }
  return j;
}

json LayerSolveJson(const LayerSolveRecord& r) {
  const SampleSummary s = Summarize(r.solve_us);
  const double count = static_cast<double>(r.solve_us.size());
  json out = {{"count", s.count},
          {"mean_us", Number(s.mean)},
          {"p50_us", Number(s.p50)},
          {"p95_us", Number(s.p95)},
          {"p99_us", Number(s.p99)},
          {"max_us", Number(s.max)},
          {"mean_iterations", Number(count > 0 ? static_cast<double>(r.iterations) / count
                                                 : std::nan(""))},
          {"failures", r.failures},
          {"not_converged", r.not_converged}};
  AddBackendCounts(r.reference_solves, r.fallbacks, &out);
  return out;
}

json StepTimingJson(const StepTiming& t) {
  const auto stats = [](const std::vector<double>& v) {
    const SampleSummary s = Summarize(v);
    return json{{"mean", Number(s.mean)}, {"p50", Number(s.p50)}, {"p95", Number(s.p95)},
                {"p99", Number(s.p99)}, {"max", Number(s.max)}};
  };
  json cpu = json::array(), preempted = json::array();
  for (double x : t.cpu_us) cpu.push_back(Number(x));
  for (double x : t.preempted_us) preempted.push_back(Number(x));
  return {{"cpu_us", Number(t.cpu_us_total)},
          {"wall_us", Number(t.wall_us_total)},
          {"preempted_fraction",
           Number(t.wall_us_total > 0
                      ? std::max(0.0, t.wall_us_total - t.cpu_us_total) / t.wall_us_total
                      : std::nan(""))},
          {"step_cpu_us", stats(t.cpu_us)},
          {"step_preempted_us", stats(t.preempted_us)},
          {"steps", {{"cpu_us", cpu}, {"preempted_us", preempted}}}};
}

json SeparationJson(const SeparationMetrics& s) {
  return {{"min_distance", s.min_distance ? Number(*s.min_distance) : json(nullptr)},
          {"step", Optional(s.step)},
          {"vessels", s.min_distance ? json(s.vessels) : json(nullptr)},
          {"steps_below_safety", s.steps_below_safety},
          {"collision", s.collision()}};
}

json ScoresJson(const RobustnessScores& scores) {
  json out = json::object();
  for (ScoreKind k : kAllScores) out[ToString(k)] = Number(ScoreOf(scores, k));
  return out;
}

}  // namespace

json TrialMetricsJson(const TrialMetrics& m) {
  const bool pv = m.post_verification;
  json faults = json::array();
  for (const FaultMetrics& f : m.faults) {
    if (!f.in_run) {
      // Never injected: neither detected nor missed.
      faults.push_back({{"detected", nullptr},
                        {"detection_delay", nullptr},
                        {"detected_late", nullptr},
                        {"late_after_end", nullptr},
                        {"onset", nullptr},
                        {"recovery_steps", nullptr},
                        {"out_of_band_steps", nullptr},
                        {"peak_formation_error", nullptr}});
      continue;
    }
    faults.push_back({{"detected", pv ? json(f.detected) : json(nullptr)},
                      {"detection_delay", Optional(f.detection_delay)},
                      {"detected_late", pv ? json(f.detected_late) : json(nullptr)},
                      {"late_after_end", Optional(f.late_after_end)},
                      {"onset", Optional(f.onset)},
                      {"recovery_steps", Optional(f.recovery_steps)},
                      {"out_of_band_steps", f.out_of_band_steps},
                      {"peak_formation_error", Number(f.peak_formation_error)}});
  }
  json excursions = json::array();
  for (const Excursion& x : m.excursions) {
    excursions.push_back({{"start", x.start},
                          {"length", Optional(x.length)},
                          {"peak_formation_error", Number(x.peak_formation_error)}});
  }
  json out = {{"converged_step", Optional(m.converged_step)},
          {"final_formation_error", Number(m.final_formation_error)},
          {"peak_formation_error", m.peak_formation_error ? Number(*m.peak_formation_error)
                                                          : json(nullptr)},
          {"rms_formation_error", Number(m.rms_formation_error)},
          {"excursions", excursions},
          {"longest_excursion", m.longest_excursion()},
          {"unrecovered", m.unrecovered()},
          {"false_alarms", pv ? json(m.false_alarms) : json(nullptr)},
          {"isolated_vessels", m.isolated_vessels},
          {"diverged", m.diverged},
          {"success", m.success},
          {"post_verification", pv},
          {"faults", faults},
          {"scores", ScoresJson(m.scores)},
          {"separation", SeparationJson(m.separation)}};
  if (m.network) {
    out["network"] = {{"messages", m.network->messages},
                      {"lost", m.network->lost},
                      {"delayed", m.network->delayed},
                      {"stale", m.network->stale}};
  }
  return out;
}

json RunToJson(const Scenario& scenario, const TrialOptions& options, const TrialResult& r) {
  json vessels = json::array();
  for (size_t i = 0; i < r.vessels.size(); ++i) {
    const VesselTrace& tr = r.vessels[i];
    json pose = json::array(), velocity = json::array(), upper = json::array(),
         lower = json::array(), lower_output = json::array(), residuals = json::array();
    for (size_t t = 0; t < tr.pose.size(); ++t) {
      pose.push_back(Vec(tr.pose[t]));
      velocity.push_back(Vec(tr.velocity[t]));
      upper.push_back(Vec(tr.upper_input[t]));
      lower.push_back(Vec(tr.lower_input[t]));
      lower_output.push_back(Vec(tr.lower_output[t]));
      json step = json::array();
      for (const ResidualRecord& rr : tr.residuals[t]) {
        json entry = {{"sender", VesselId(rr.sender)}, {"r", Number(rr.r)}};
        // A late message (network latency) says when it was sent.
        if (rr.sent_step != static_cast<int>(t)) entry["sent_step"] = rr.sent_step;
        step.push_back(entry);
      }
      residuals.push_back(step);
    }
    vessels.push_back({{"id", VesselId(static_cast<int>(i))},
                       {"pose", pose},
                       {"velocity", velocity},
                       {"upper_input", upper},
                       {"lower_input", lower},
                       {"lower_output", lower_output},
                       {"residuals", residuals}});
  }
  json formation = json::array(), shape = json::array(), separation = json::array();
  for (double e : r.formation_error) formation.push_back(Number(e));
  for (double e : r.shape_error) shape.push_back(Number(e));
  for (const PairSeparation& d : r.separation) {
    separation.push_back({{"distance", Number(d.distance)},
                          {"vessels", d.first > 0 ? json::array({d.first, d.second}) : json(nullptr)}});
  }
  json events = json::array();
  for (const Event& e : r.events) events.push_back(EventJson(e));
  json upper = LayerSolveJson(r.upper);
  upper["max_terminal_residual"] = Number(r.upper.max_terminal_residual);
  return {{"schema", "usvdmpc.run/2"},
          {"seed", options.seed},
          {"trial", options.trial_index},
          // Of every length below (positions, errors, residuals).
          {"length_unit", scenario.length_unit},
          {"warnings", ScenarioWarnings(scenario)},
          {"scenario", ScenarioToJson(scenario)},
          {"dt", scenario.dt},
          {"steps", scenario.steps},
          {"steps_run", r.steps_run},
          {"vessels", vessels},
          {"formation_error", formation},
          {"shape_error", shape},
          {"min_separation", separation},
          {"events", events},
          {"metrics", TrialMetricsJson(r.metrics)},
          {"solver", {{"upper", upper}, {"lower", LayerSolveJson(r.lower)}}},
          {"timing", StepTimingJson(r.timing)}};
}

std::string RunSummaryText(const Scenario& s, const TrialResult& r) {
  std::ostringstream out;
  char buf[256];
  const TrialMetrics& m = r.metrics;
  const char* unit = s.length_unit.c_str();
  std::snprintf(buf, sizeof buf, "scenario %s: %s, %s plant, %d steps%s\n", s.name.c_str(),
                ToString(s.algorithm), ToString(s.plant), r.steps_run,
                m.diverged ? " (DIVERGED)" : "");
  out << buf;
  if (m.converged_step) {
    std::snprintf(buf, sizeof buf,
                  "  converged at step %d; final formation error %.3g %s, peak after "
                  "convergence %.3g %s, RMS %.3g %s\n",
                  *m.converged_step, m.final_formation_error, unit, *m.peak_formation_error, unit,
                  m.rms_formation_error, unit);
  } else {
    std::snprintf(buf, sizeof buf, "  never converged; final formation error %.3g %s\n",
                  m.final_formation_error, unit);
  }
  out << buf;
  for (size_t i = 0; i < m.faults.size(); ++i) {
    const FaultMetrics& f = m.faults[i];
    if (!f.in_run) continue;
    std::string detected = "n/a";
    if (m.post_verification) {
      detected = f.detected        ? "after " + std::to_string(*f.detection_delay) + " steps"
                 : f.detected_late ? "only late (" + std::to_string(*f.late_after_end) +
                                         " steps after its end)"
                                   : "no";
    }
    std::string band = "E stayed in band";
    if (f.onset) {
      band = "E out of band from step " + std::to_string(*f.onset) + " (" +
             std::to_string(f.out_of_band_steps) + " steps), " +
             (f.recovery_steps ? "recovered " + std::to_string(*f.recovery_steps) +
                                     " steps after the start"
                               : std::string("not recovered"));
    }
    std::snprintf(buf, sizeof buf, "  fault %zu (%s, steps %d-%d): detected %s; %s; peak %.3g %s\n",
                  i, ToString(s.faults[i].type), s.faults[i].start, s.faults[i].end,
                  detected.c_str(), band.c_str(), f.peak_formation_error, unit);
    out << buf;
  }
  if (!m.excursions.empty()) {
    std::snprintf(buf, sizeof buf, "  %zu excursion(s) after convergence, longest %d steps%s\n",
                  m.excursions.size(), m.longest_excursion(),
                  m.unrecovered() ? ", one still open at the end" : "");
    out << buf;
  }
  for (const Event& e : r.events) {
    if (e.type == EventType::kLinkDeclaredFailed) {
      std::snprintf(buf, sizeof buf,
                    "  step %d: link %d->%d declared failed (r = %.3g, %s statistic %.3g)\n",
                    e.step, VesselId(e.sender), VesselId(e.receiver), e.residual,
                    ToString(s.pv.detector),
                    e.statistic);
      out << buf;
    } else if (e.type == EventType::kBackupActivated) {
      std::snprintf(buf, sizeof buf, "  step %d: backup %d->%d activated\n", e.step,
                    VesselId(e.sender), VesselId(e.receiver));
      out << buf;
    } else if (e.type == EventType::kIsolated) {
      std::snprintf(buf, sizeof buf, "  step %d: vessel %d isolated\n", e.step,
                    VesselId(e.vessel));
      out << buf;
    }
  }
  if (m.separation.min_distance) {
    std::snprintf(buf, sizeof buf,
                  "  minimum separation %.3g %s (vessels %d and %d, step %d); %d steps below "
                  "the safety distance %g %s\n",
                  *m.separation.min_distance, unit, m.separation.vessels[0],
                  m.separation.vessels[1], *m.separation.step, m.separation.steps_below_safety,
                  s.success.safety_distance, unit);
    out << buf;
  }
  std::snprintf(buf, sizeof buf, "  false alarms %d; isolated vessels %d; success %s\n",
                m.false_alarms, m.isolated_vessels, m.success ? "yes" : "no");
  out << buf;
  for (const auto& [name, rec] : {std::pair<const char*, const LayerSolveRecord*>{"upper", &r.upper},
                                  {"lower", &r.lower}}) {
    const SampleSummary t = Summarize(rec->solve_us);
    if (t.count == 0) {  // e.g. a run that diverged before its first solve
      std::snprintf(buf, sizeof buf, "  %s layer: no solves\n", name);
      out << buf;
      continue;
    }
    std::snprintf(buf, sizeof buf,
                  "  %s layer: %lld solves, mean %.1f us, p50 %.1f us, p95 %.1f us, "
                  "%.2f iterations/solve, %d failures\n",
                  name, t.count, t.mean, t.p50, t.p95,
                  t.count ? static_cast<double>(rec->iterations) / t.count : 0.0, rec->failures);
    out << buf;
  }
  return out.str();
}

}  // namespace usvdmpc
