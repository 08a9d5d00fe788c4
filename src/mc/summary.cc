#include "usvdmpc/mc/summary.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <sstream>

#include "usvdmpc/agent/detector.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/base/errors.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/io/scenario_paths.h"
#include "usvdmpc/mc/meta.h"
#include "usvdmpc/model/vessel.h"
#include "mc/cell_description.h"

namespace usvdmpc {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

double RateOf(const json& x) { return x.is_number() ? x.get<double>() : std::nan(""); }

// The cell entry from the cell's description.
json CellEntry(const SweepSpec& spec,
               long long cell,
               const CellDescription& description,
               const CellAccumulator& acc,
               bool stopped_by_rule) {
  const CellLocation at = LocateCell(spec, cell);
  json keys = json::array();
  for (const GridAxis& axis : spec.grids[at.grid].axes) keys.push_back(axis.path);
  json out = {{"params", CellParams(spec, cell)},
              // Which sub-grid of `grid` the cell comes from and the keys it
              // sets (in file order): the other params are base values.
              {"grid_index", at.grid},
              {"grid_keys", keys}};
  WriteCellDescription(description, &out);
  out.update(acc.Statistics());
  out["stopped_by_rule"] = stopped_by_rule;
  out["state"] = acc.State();
  return out;
}

// The ROC curves of RocCurves, with each cell's description.
json RocCurvesOf(const json& cells, const std::vector<CellDescription>& described) {
  struct Curve {
    json params;
    std::string detector, key;
    std::vector<size_t> cells;
  };
  std::vector<Curve> curves;
  std::map<std::string, size_t> index;
  for (size_t c = 0; c < cells.size(); ++c) {
    const CellDescription& d = described[c];
    if (!d.detector || d.faults_per_trial == 0) continue;
    const std::string detector = DescriptorOf(*d.detector).name;
    const std::string key = d.threshold_key();
    const json& params = cells[c]["params"];
    if (!params.contains(key) || !params[key].is_number()) continue;
    json others = params;
    others.erase(key);
    const std::string id = detector + " " + others.dump();
    if (!index.count(id)) {
      index[id] = curves.size();
      curves.push_back({others, detector, key, {}});
    }
    curves[index[id]].cells.push_back(c);
  }

  // The fault-free twin of a cell: params equal but for `faults`, none.
  const auto twin_of = [&](size_t c) -> std::optional<size_t> {
    json mine = cells[c]["params"];
    if (!mine.contains("faults")) return std::nullopt;
    mine.erase("faults");
    for (size_t d = 0; d < cells.size(); ++d) {
      if (d == c || described[d].faults_per_trial != 0) continue;
      json theirs = cells[d]["params"];
      if (!theirs.contains("faults")) continue;
      theirs.erase("faults");
      if (theirs == mine) return d;
    }
    return std::nullopt;
  };

  json out = json::array();
  for (const Curve& curve : curves) {
    json points = json::array();
    int twins = 0;
    for (size_t c : curve.cells) {
      const json& cell = cells[c];
      const json& d = cell["detection"];
      const std::optional<size_t> twin = twin_of(c);
      const json& fa_cell = twin ? cells[*twin] : cell;
      const json& fa = fa_cell["detection"];
      twins += twin ? 1 : 0;
      points.push_back({{"threshold", cell["params"][curve.key]},
                        {"cell", c},
                        {"twin_cell", twin ? json(*twin) : json(nullptr)},
                        {"faults", d["faults"]},
                        {"detected", d["detected"]},
                        {"detection_rate", d["rate"]},
                        {"detection_ci95", d["ci95"]},
                        {"late_rate", d["late"]["rate"]},
                        {"late_ci95", d["late"]["ci95"]},
                        {"delay_steps", d["delay_steps"]},
                        {"false_alarm_trials", fa["false_alarm_trials"]},
                        {"trials", fa_cell["trials"]},
                        {"false_alarm_rate", fa["false_alarm_rate"]},
                        {"false_alarm_ci95", fa["false_alarm_ci95"]}});
    }
    std::stable_sort(points.begin(), points.end(), [](const json& a, const json& b) {
      return a["threshold"].get<double>() < b["threshold"].get<double>();
    });
    // Trapezoids through the points in order of (FA, detection), from
    // (0, 0) to (1, 1).
    std::vector<std::array<double, 2>> xy;
    for (const json& p : points) {
      const double x = RateOf(p["false_alarm_rate"]), y = RateOf(p["detection_rate"]);
      if (std::isfinite(x) && std::isfinite(y)) xy.push_back({x, y});
    }
    json auc = nullptr;
    if (!xy.empty()) {
      std::sort(xy.begin(), xy.end());
      xy.insert(xy.begin(), {0.0, 0.0});
      xy.push_back({1.0, 1.0});
      double area = 0.0;
      for (size_t i = 1; i < xy.size(); ++i) {
        area += (xy[i][0] - xy[i - 1][0]) * 0.5 * (xy[i][1] + xy[i - 1][1]);
      }
      auc = area;
    }
    json operating = json::object();
    for (const auto& [name, limit] : {std::pair{"fa_le_1pct", 0.01}, std::pair{"fa_le_5pct", 0.05}}) {
      const json* best = nullptr;
      for (const json& p : points) {
        const double x = RateOf(p["false_alarm_rate"]), y = RateOf(p["detection_rate"]);
        if (!(x <= limit) || !std::isfinite(y)) continue;
        if (!best || y > RateOf((*best)["detection_rate"]) ||
            (y == RateOf((*best)["detection_rate"]) && x < RateOf((*best)["false_alarm_rate"]))) {
          best = &p;
        }
      }
      operating[name] = best ? json{{"max_false_alarm_rate", limit},
                                    {"threshold", (*best)["threshold"]},
                                    {"cell", (*best)["cell"]},
                                    {"detection_rate", (*best)["detection_rate"]},
                                    {"detection_ci95", (*best)["detection_ci95"]},
                                    {"late_rate", (*best)["late_rate"]},
                                    {"late_ci95", (*best)["late_ci95"]},
                                    {"delay_steps", (*best)["delay_steps"]},
                                    {"false_alarm_rate", (*best)["false_alarm_rate"]},
                                    {"false_alarm_ci95", (*best)["false_alarm_ci95"]}}
                             : json(nullptr);
    }
    // The false-alarm rates the points cover: an AUC over a narrow range is
    // mostly the segments drawn to (0, 0) and (1, 1).
    json fa_range = nullptr;
    if (!xy.empty()) fa_range = json::array({xy[1][0], xy[xy.size() - 2][0]});
    const int n = static_cast<int>(curve.cells.size());
    out.push_back({{"detector", curve.detector},
                   {"threshold_key", curve.key},
                   {"params", curve.params},
                   {"false_alarms_from", twins == n   ? "fault-free twin cells"
                                         : twins == 0 ? "the same cells"
                                                      : "twin cells where present, else the same cells"},
                   {"points", points},
                   {"auc", auc},
                   {"false_alarm_range", fa_range},
                   {"operating_points", operating}});
  }
  return out;
}

}  // namespace

json CellSummaryJson(const SweepSpec& spec,
                     long long cell,
                     const CellAccumulator& acc,
                     bool stopped_by_rule) {
  return CellEntry(spec, cell, DescribeCell(spec, cell), acc, stopped_by_rule);
}

json RocCurves(const json& cells) {
  std::vector<CellDescription> described;
  for (const json& cell : cells) described.push_back(CellDescriptionFromJson(cell));
  return RocCurvesOf(cells, described);
}

json SweepSummaryJson(const SweepSpec& spec,
                      const std::vector<CellAccumulator>& accumulators,
                      const std::vector<bool>& stopped_by_rule,
                      const SweepRunInfo& info) {
  json cells = json::array();
  std::vector<CellDescription> described;  // once per cell, for the entry and the ROC
  long long trials = 0;
  for (long long c = 0; c < static_cast<long long>(accumulators.size()); ++c) {
    const CellAccumulator& acc = accumulators[static_cast<size_t>(c)];
    trials += acc.trials_seen();
    described.push_back(DescribeCell(spec, c));
    cells.push_back(CellEntry(spec, c, described.back(), acc,
                              c < static_cast<long long>(stopped_by_rule.size()) &&
                                  stopped_by_rule[static_cast<size_t>(c)]));
  }
  json meta = MetaJson(info.threads, info.wall_seconds, spec.seed);
  meta.update({{"ranks", info.ranks},
               {"trials", trials},
               {"trials_run", info.trials_run},
               {"trials_resumed", info.trials_resumed},
               {"trials_per_second",
                Number(info.wall_seconds > 0
                           ? static_cast<double>(info.trials_run) / info.wall_seconds
                           : std::nan(""))},
               {"trials_per_cell", spec.trials},
               {"sweep_hash", SweepHash(spec)},
               {"shard", std::to_string(info.shard.index) + "/" + std::to_string(info.shard.count)}});
  json summary = {{"schema", kSummarySchema},
                  {"complete", info.complete},
                  {"meta", meta},
                  {"sweep", spec.as_given},
                  {"cells", cells}};
  summary["roc"] = RocCurvesOf(summary["cells"], described);
  return summary;
}

ordered_json TrialRecordJson(const TrialRecord& r) {
  ordered_json out;
  out["status"] = ToString(r.status);
  if (!r.error.empty()) out["error"] = r.error;
  if (r.status == TrialStatus::kCompleted) {
    out["metrics"] = ordered_json(TrialMetricsJson(r.metrics));
    const auto layer = [](const LayerTotals& t) {
      ordered_json layer_json{{"solves", t.solves},
                              {"iterations", t.iterations},
                              {"failures", t.failures},
                              {"not_converged", t.not_converged}};
      AddBackendCounts(t.reference_solves, t.fallbacks, &layer_json);
      return layer_json;
    };
    out["solver"] = {{"upper", layer(r.upper)}, {"lower", layer(r.lower)}};
  } else {
    out["metrics"] = nullptr;
  }
  return out;
}

TrialRecord TrialRecordFromJson(const json& line, const std::string& source) {
  TrialRecord r;
  try {
    r.cell = line.at("cell").get<long long>();
    r.trial = line.at("trial").get<long long>();
    const std::string status = line.value("status", "");
    if (status == "completed") {
      r.status = TrialStatus::kCompleted;
      r.metrics = TrialMetricsFromJson(line.at("metrics"), source);
      for (auto [totals, name] : {std::pair{&r.upper, "upper"}, std::pair{&r.lower, "lower"}}) {
        const json& s = line.at("solver").at(name);
        totals->solves = s.at("solves").get<long long>();
        totals->iterations = s.at("iterations").get<long long>();
        totals->failures = s.at("failures").get<long long>();
        totals->not_converged = s.at("not_converged").get<long long>();
        totals->reference_solves = s.value("reference_solves", 0LL);
        totals->fallbacks = s.value("fallbacks", 0LL);
      }
    } else if (status == "invalid" || status == "failed") {
      r.status = status == "invalid" ? TrialStatus::kInvalid : TrialStatus::kFailed;
      r.error = line.value("error", "");
    } else {
      throw InputError(source, "status", "unknown trial status \"" + status + "\"");
    }
  } catch (const json::exception& e) {
    throw InputError(source, "", std::string("malformed trial record: ") + e.what());
  }
  return r;
}

TrialLineWriter::TrialLineWriter(const SweepSpec& spec) : spec_(spec), hash_(SweepHash(spec)) {}

ordered_json TrialLineJson(const SweepSpec& spec, const TrialRecord& record) {
  return TrialLineWriter(spec).Line(record);
}

ordered_json TrialLineWriter::Line(const TrialRecord& r) const {
  const SweepSpec& spec = spec_;
  const TrialDocument doc = MakeTrialDocument(spec, r.cell, static_cast<uint64_t>(r.trial));
  ordered_json line;
  line["schema"] = kTrialSchema;
  line["sweep"] = spec.file_path.empty() ? ordered_json(nullptr) : ordered_json(spec.file_path);
  line["sweep_hash"] = hash_;
  line["cell"] = r.cell;
  line["params"] = ordered_json(CellParams(spec, r.cell));
  line["trial"] = r.trial;
  line["seed"] = spec.seed;
  line["draws"] = ordered_json(doc.draws);
  if (!doc.not_applied.empty()) line["draws_not_applied"] = doc.not_applied;
  line.update(TrialRecordJson(r));
  line["scenario"] = ordered_json(doc.scenario);
  return line;
}

namespace {

// "pv.sigma=0.5 faults=[{…}]": long values (a whole fault list) are cut, the
// JSON has them in full.
std::string ParamsText(const json& params) {
  std::string text;
  for (const auto& item : params.items()) {
    std::string value = item.value().dump();
    if (value.size() > 24) value = value.substr(0, 20) + "...";
    text += (text.empty() ? "" : " ") + item.key() + "=" + value;
  }
  return text.empty() ? "(no grid)" : text;
}

}  // namespace

std::string SweepSummaryText(const json& summary) {
  std::ostringstream text;
  const json& meta = summary["meta"];
  const auto percent = [](const json& rate) {
    if (rate.is_null()) return std::string("-");
    char buffer[16];
    std::snprintf(buffer, sizeof buffer, "%.1f%%", 100.0 * rate.get<double>());
    return std::string(buffer);
  };
  char line[320];
  std::snprintf(line, sizeof line,
                "%zu cells, %lld trials (%lld run here) on %d threads in %.1f s (%.1f trials/s)%s\n",
                summary["cells"].size(), meta["trials"].get<long long>(),
                meta["trials_run"].get<long long>(),
                meta["threads"].is_number() ? meta["threads"].get<int>() : 0,
                meta["wall_seconds"].is_null() ? 0.0 : meta["wall_seconds"].get<double>(),
                meta["trials_per_second"].is_null() ? 0.0 : meta["trials_per_second"].get<double>(),
                summary["complete"].get<bool>() ? "" : " -- INCOMPLETE (interrupted)");
  text << line;
  long long invalid = 0, failed = 0;
  size_t index = 0;
  for (const json& cell : summary["cells"]) {
    invalid += cell["invalid_trials"].get<long long>();
    failed += cell["failed_trials"].get<long long>();
    const json& d = cell["detection"];
    text << "  cell " << index++ << " " << ParamsText(cell["params"]) << ": success "
         << cell["success"]["count"].get<long long>() << "/" << cell["trials"].get<long long>()
         << " (" << percent(cell["success"]["rate"]) << "), detected " << percent(d["rate"])
         << " (late " << percent(d["late"]["rate"]) << "), false alarms "
         << percent(d["false_alarm_rate"]) << "\n";
  }
  for (const json& curve : summary["roc"]) {
    std::snprintf(line, sizeof line, "  ROC %s over %s %s: AUC %s", curve["detector"].get<std::string>().c_str(),
                  curve["threshold_key"].get<std::string>().c_str(),
                  ParamsText(curve["params"]).c_str(),
                  curve["auc"].is_null() ? "-" : std::to_string(curve["auc"].get<double>()).substr(0, 5).c_str());
    text << line;
    const json& op = curve["operating_points"]["fa_le_1pct"];
    if (op.is_null()) {
      text << "; no threshold at <= 1% false alarms\n";
    } else {
      text << "; at <= 1% false alarms " << curve["threshold_key"].get<std::string>() << " = "
           << op["threshold"].dump() << " detects " << percent(op["detection_rate"]) << "\n";
    }
  }
  if (invalid > 0) text << "  " << invalid << " trials had an invalid drawn scenario\n";
  if (failed > 0) text << "  WARNING: " << failed << " trials failed with an internal error\n";
  return text.str();
}

json MergeSummaries(const std::vector<json>& summaries, const std::vector<std::string>& sources) {
  if (summaries.empty()) throw std::invalid_argument("MergeSummaries: nothing to merge");
  const auto need = [&](size_t i, bool ok, const std::string& path, const std::string& what) {
    if (!ok) throw InputError(sources[i], path, what);
  };
  for (size_t i = 0; i < summaries.size(); ++i) {
    const json& s = summaries[i];
    need(i, s.is_object() && s.value("schema", "") == kSummarySchema, "schema",
         std::string("not a ") + kSummarySchema + " document");
    need(i, s.contains("meta") && s["meta"].is_object() && s["meta"].contains("sweep_hash") &&
                s["meta"]["sweep_hash"].is_string() && s["meta"].contains("shard") &&
                s["meta"]["shard"].is_string() && s["meta"].contains("trials_per_cell"),
         "meta", "needs sweep_hash, shard and trials_per_cell");
    need(i, s.contains("cells") && s["cells"].is_array(), "cells", "expected a list");
  }
  const json& first = summaries[0];
  const std::string hash = first["meta"]["sweep_hash"];
  long long shards = -1;
  std::vector<bool> seen;
  long long trials = 0, trials_run = 0, trials_resumed = 0;
  double wall = 0.0, throughput = 0.0;
  bool complete = true;
  json merged_from = json::array();
  std::vector<CellAccumulator> cells(first["cells"].size());
  for (size_t i = 0; i < summaries.size(); ++i) {
    const json& s = summaries[i];
    const json& meta = s["meta"];
    need(i, meta["sweep_hash"] == hash, "meta.sweep_hash",
         "another sweep than " + sources[0] + " (hash " + meta["sweep_hash"].get<std::string>() +
             " vs " + hash + "): only shards of one sweep merge");
    need(i, meta["trials_per_cell"] == first["meta"]["trials_per_cell"], "meta.trials_per_cell",
         "a different number of trials per cell than " + sources[0]);
    need(i, s["cells"].size() == cells.size(), "cells", "a different number of cells than " + sources[0]);
    const std::string shard = meta["shard"];
    long long k = -1, n = -1;
    if (std::sscanf(shard.c_str(), "%lld/%lld", &k, &n) != 2 || n < 1 || k < 0 || k >= n) {
      need(i, false, "meta.shard", "expected K/N, got \"" + shard + "\"");
    }
    if (shards < 0) {
      shards = n;
      seen.assign(static_cast<size_t>(n), false);
    }
    need(i, n == shards, "meta.shard",
         "shard " + shard + " is one of " + std::to_string(n) + ", the others of " +
             std::to_string(shards) + ": the shards overlap");
    need(i, !seen[static_cast<size_t>(k)], "meta.shard",
         "shard " + shard + " appears twice: the shards overlap");
    seen[static_cast<size_t>(k)] = true;
    complete = complete && s.value("complete", false);
    trials += meta.value("trials", 0LL);
    trials_run += meta.value("trials_run", 0LL);
    trials_resumed += meta.value("trials_resumed", 0LL);
    if (meta.contains("wall_seconds") && meta["wall_seconds"].is_number()) {
      wall = std::max(wall, meta["wall_seconds"].get<double>());
    }
    if (meta.contains("trials_per_second") && meta["trials_per_second"].is_number()) {
      throughput += meta["trials_per_second"].get<double>();
    }
    merged_from.push_back({{"source", sources[i]},
                           {"shard", shard},
                           {"complete", s.value("complete", false)},
                           {"threads", meta.value("threads", 0)},
                           {"trials_run", meta.value("trials_run", 0LL)},
                           {"wall_seconds", meta.contains("wall_seconds") ? meta["wall_seconds"] : json(nullptr)},
                           {"git_commit", meta.value("git_commit", "")},
                           // Whose malloc timed the shard's trials.
                           {"allocator", meta.value("allocator", json(nullptr))}});
    for (size_t c = 0; c < cells.size(); ++c) {
      const json& cell = s["cells"][c];
      const std::string path = "cells[" + std::to_string(c) + "]";
      need(i, cell.is_object() && cell.contains("params") && cell.contains("state"), path,
           "needs params and state");
      need(i, cell["params"] == first["cells"][c]["params"], path + ".params",
           "differs from " + sources[0] + ": not the same sweep");
      cells[c].Merge(CellAccumulator::FromState(cell["state"], sources[i], path + ".state"));
    }
  }
  complete = complete && std::all_of(seen.begin(), seen.end(), [](bool b) { return b; });
  json out_cells = json::array();
  for (size_t c = 0; c < cells.size(); ++c) {
    const json& cell = first["cells"][c];
    json entry = {{"params", cell["params"]},
                  {"grid_index", cell.value("grid_index", 0)},
                  {"grid_keys", cell.value("grid_keys", json::array())},
                  {"detector", cell.value("detector", json(nullptr))},
                  {"faults_per_trial", cell.value("faults_per_trial", 0)},
                  {"length_unit", cell.value("length_unit", "L")}};
    entry.update(cells[c].Statistics());
    bool stopped = false;
    for (const json& s : summaries) stopped = stopped || s["cells"][c].value("stopped_by_rule", false);
    entry["stopped_by_rule"] = stopped;
    entry["state"] = cells[c].State();
    out_cells.push_back(entry);
  }
  std::string shard_text;
  for (size_t k = 0; k < seen.size(); ++k) {
    if (!seen[k]) continue;
    // Two appends: GCC 12's -Wrestrict misreads `(cond ? "" : ",") + text`.
    if (!shard_text.empty()) shard_text += ",";
    shard_text += std::to_string(k);
  }
  // The longest shard's wall time (shards run side by side) and their
  // summed rates; no thread count of its own.
  json meta = MetaJson(nullptr, wall, first["meta"].value("seed", json(nullptr)));
  meta.update({{"trials", trials},
               {"trials_run", trials_run},
               {"trials_resumed", trials_resumed},
               {"trials_per_second", throughput},
               {"trials_per_cell", first["meta"]["trials_per_cell"]},
               {"sweep_hash", hash},
               {"shard", shards == 1 ? std::string("0/1")
                                     : shard_text + "/" + std::to_string(shards)},
               {"merged_from", merged_from}});
  json summary = {{"schema", kSummarySchema},
                  {"complete", complete},
                  {"meta", meta},
                  {"sweep", first.value("sweep", json(nullptr))},
                  {"cells", out_cells}};
  summary["roc"] = RocCurves(summary["cells"]);
  return summary;
}

TrialMetrics TrialMetricsFromJson(const json& m, const std::string& source) {
  const auto fail = [&](const std::string& path, const std::string& what) {
    throw InputError(source, "metrics." + path, what);
  };
  const auto get = [&](const json& v, const char* key, const std::string& where) -> const json& {
    if (!v.is_object() || !v.contains(key)) fail(where + key, "missing");
    return v[key];
  };
  const auto optional_int = [&](const json& v, const char* key,
                                const std::string& where) -> std::optional<int> {
    const json& x = get(v, key, where);
    if (x.is_null()) return std::nullopt;
    if (!x.is_number_integer()) fail(where + key, "expected an integer or null");
    return x.get<int>();
  };
  const auto real = [&](const json& v, const char* key, const std::string& where) {
    const json& x = get(v, key, where);
    if (x.is_null()) return std::numeric_limits<double>::quiet_NaN();
    if (!x.is_number()) fail(where + key, "expected a number or null");
    return x.get<double>();
  };
  const auto boolean = [&](const json& v, const char* key, const std::string& where) {
    const json& x = get(v, key, where);
    if (x.is_null()) return false;
    if (!x.is_boolean()) fail(where + key, "expected a boolean");
    return x.get<bool>();
  };
  TrialMetrics out;
  out.converged_step = optional_int(m, "converged_step", "");
  out.final_formation_error = real(m, "final_formation_error", "");
  const double peak = real(m, "peak_formation_error", "");
  if (!get(m, "peak_formation_error", "").is_null()) out.peak_formation_error = peak;
  out.rms_formation_error = real(m, "rms_formation_error", "");
  const json& excursions = get(m, "excursions", "");
  if (!excursions.is_array()) fail("excursions", "expected a list");
  for (size_t i = 0; i < excursions.size(); ++i) {
    const std::string where = "excursions[" + std::to_string(i) + "].";
    Excursion x;
    const std::optional<int> start = optional_int(excursions[i], "start", where);
    if (!start) fail(where + "start", "expected an integer");
    x.start = *start;
    x.length = optional_int(excursions[i], "length", where);
    x.peak_formation_error = real(excursions[i], "peak_formation_error", where);
    out.excursions.push_back(x);
  }
  // false_alarms is null without post-verification.
  out.false_alarms = optional_int(m, "false_alarms", "").value_or(0);
  const std::optional<int> isolated = optional_int(m, "isolated_vessels", "");
  if (!isolated) fail("isolated_vessels", "expected an integer");
  out.isolated_vessels = *isolated;
  out.diverged = boolean(m, "diverged", "");
  out.success = boolean(m, "success", "");
  out.post_verification = boolean(m, "post_verification", "");
  const json& faults = get(m, "faults", "");
  if (!faults.is_array()) fail("faults", "expected a list");
  for (size_t i = 0; i < faults.size(); ++i) {
    const std::string where = "faults[" + std::to_string(i) + "].";
    const json& f = faults[i];
    FaultMetrics fm;
    const std::optional<int> out_of_band = optional_int(f, "out_of_band_steps", where);
    fm.in_run = out_of_band.has_value();
    if (fm.in_run) {
      fm.out_of_band_steps = *out_of_band;
      fm.detected = boolean(f, "detected", where);
      fm.detection_delay = optional_int(f, "detection_delay", where);
      fm.detected_late = boolean(f, "detected_late", where);
      fm.late_after_end = optional_int(f, "late_after_end", where);
      fm.onset = optional_int(f, "onset", where);
      fm.recovery_steps = optional_int(f, "recovery_steps", where);
      fm.peak_formation_error = real(f, "peak_formation_error", where);
    }
    out.faults.push_back(fm);
  }
  // Lines written before the scores existed have none: they stay NaN.
  if (m.contains("scores")) {
    const json& scores = m["scores"];
    if (!scores.is_object()) fail("scores", "expected an object");
    out.scores.margin = real(scores, "margin", "scores.");
    out.scores.stealth_margin = real(scores, "stealth_margin", "scores.");
    out.scores.detection_delay = real(scores, "detection_delay", "scores.");
  }
  // Likewise for the collision measures (left empty).
  if (m.contains("separation")) {
    const json& sep = m["separation"];
    if (!sep.is_object()) fail("separation", "expected an object");
    if (!get(sep, "min_distance", "separation.").is_null()) {
      out.separation.min_distance = real(sep, "min_distance", "separation.");
      out.separation.step = optional_int(sep, "step", "separation.");
      const json& v = get(sep, "vessels", "separation.");
      if (!v.is_array() || v.size() != 2 || !v[0].is_number_integer() ||
          !v[1].is_number_integer()) {
        fail("separation.vessels", "expected [i, j]");
      }
      out.separation.vessels = {v[0].get<int>(), v[1].get<int>()};
    }
    const std::optional<int> below = optional_int(sep, "steps_below_safety", "separation.");
    if (!below || *below < 0) fail("separation.steps_below_safety", "expected an integer >= 0");
    out.separation.steps_below_safety = *below;
  }
  // The network's counts are there only for scenarios with network
  // conditions.
  if (m.contains("network")) {
    const json& net = m["network"];
    if (!net.is_object()) fail("network", "expected an object");
    const auto count = [&](const char* key) {
      const json& x = get(net, key, "network.");
      if (!x.is_number_integer() || x.get<long long>() < 0) {
        fail(std::string("network.") + key, "expected an integer >= 0");
      }
      return x.get<long long>();
    };
    NetworkCounts c;
    c.messages = count("messages");
    c.lost = count("lost");
    c.delayed = count("delayed");
    c.stale = count("stale");
    out.network = c;
  }
  return out;
}

}  // namespace usvdmpc
