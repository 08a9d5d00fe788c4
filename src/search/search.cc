#include "usvdmpc/search/search.h"

#include <nlopt.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <sstream>
#include <stdexcept>
#include <utility>

#include "usvdmpc/mc/accumulator.h"
#include "usvdmpc/mc/evaluator.h"
#include "usvdmpc/mc/meta.h"
#include "usvdmpc/base/rng.h"
#include "usvdmpc/io/run_output.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/sim/simulation.h"
#include "usvdmpc/mc/summary.h"

namespace usvdmpc {

using nlohmann::json;
using nlohmann::ordered_json;

namespace {

const char* const kSearchKeys[] = {"scenario",  "box",          "objective",
                                   "budget",    "replications", "seed",
                                   "optimizer", "name",         "description"};

// box["faults[0].start"]: the scenario path is quoted because it has dots itself.
std::string BoxKey(const std::string& path) { return "box[" + json(path).dump() + "]"; }
std::string Index(const std::string& path, size_t i) {
  return path + "[" + std::to_string(i) + "]";
}

bool IsChoice(const DrawSpec& d) {
  return d.kind == DrawKind::kChoice || d.kind == DrawKind::kEdges;
}

// A value the penalised objective never beats: scores are bounded by
// tolerance - diverged below and the run's steps above.
constexpr double kPenalty = 1e10;

class SearchParser {
 public:
  SearchParser(std::string source, std::string base_dir, std::vector<std::string> sets)
      : source_(std::move(source)), base_dir_(std::move(base_dir)), sets_(std::move(sets)) {}

  SearchSpec Parse(const ordered_json& doc) {
    if (!doc.is_object()) Fail("", "a search must be a JSON object");
    for (const auto& item : doc.items()) {
      if (std::find(std::begin(kSearchKeys), std::end(kSearchKeys), item.key()) ==
          std::end(kSearchKeys)) {
        Fail(item.key(),
             "unknown key (a search has scenario, box, objective, budget, replications, seed, "
             "optimizer, name, description)");
      }
    }
    for (const char* required : {"scenario", "box", "objective", "budget", "seed"}) {
      if (!doc.contains(required)) Fail(required, "required");
    }
    SearchSpec spec;
    spec.source = source_;
    spec.as_given = json(doc);
    if (doc.contains("name")) spec.name = String(doc["name"], "name");
    if (doc.contains("description")) spec.description = String(doc["description"], "description");
    spec.seed = Seed(doc["seed"]);
    ParseBaseScenario(doc["scenario"], source_, base_dir_, &spec.base, &spec.base_source);
    for (const std::string& set : sets_) {
      const auto [path, value] = ParseSetArgument(set);
      SetScenarioPath(&spec.base, path, value, "--set");
    }
    spec.sets = sets_;
    ParseBox(doc["box"], &spec);
    ParseObjective(doc["objective"], &spec.objective);
    spec.budget = IntegerIn(doc["budget"], "budget", 1, kMaxSearchBudget);
    if (doc.contains("replications")) {
      spec.replications =
          static_cast<int>(IntegerIn(doc["replications"], "replications", 1, kMaxReplications));
    }
    if (spec.replications > spec.budget) {
      Fail("replications", "more replications (" + std::to_string(spec.replications) +
                               ") than the budget of trials (" + std::to_string(spec.budget) + ")");
    }
    if (doc.contains("optimizer")) ParseOptimizer(doc["optimizer"], &spec.optimizer);
    const long long arms = spec.arms();
    if (arms > kMaxArms) {
      Fail("box", "the choice keys make " + std::to_string(arms) + " combinations, more than the " +
                      std::to_string(kMaxArms) + " a search enumerates");
    }
    if (spec.points() < 2 * arms) {
      Fail("budget", "budget / replications = " + std::to_string(spec.points()) +
                         " points cannot try each of the " + std::to_string(arms) +
                         " combinations of the choice keys twice (need at least " +
                         std::to_string(2 * arms * spec.replications) + " trials)");
    }
    return spec;
  }

 private:
  [[noreturn]] void Fail(const std::string& path, const std::string& message) const {
    throw InputError(source_, path, message);
  }

  std::string String(const ordered_json& v, const std::string& path) const {
    if (!v.is_string()) Fail(path, "must be a string, got " + v.dump());
    return v.get<std::string>();
  }

  uint64_t Seed(const ordered_json& v) const {
    if (v.is_number_unsigned()) return v.get<uint64_t>();
    if (v.is_number_integer() && v.get<int64_t>() >= 0) return v.get<uint64_t>();
    Fail("seed", "must be a non-negative integer (64-bit), got " + v.dump());
  }

  long long IntegerIn(const ordered_json& v,
                      const std::string& path,
                      long long lo,
                      long long hi) const {
    if (!v.is_number_integer() || (v.is_number_unsigned() && v.get<uint64_t>() > uint64_t(hi)) ||
        v.get<int64_t>() < lo || v.get<int64_t>() > hi) {
      Fail(path, "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                     "], got " + v.dump());
    }
    return v.get<int64_t>();
  }

  double NumberIn(
      const ordered_json& v, const std::string& path, double lo, double hi, bool open_lo) const {
    if (!v.is_number() || !std::isfinite(v.get<double>()) ||
        (open_lo ? !(v.get<double>() > lo) : !(v.get<double>() >= lo)) || v.get<double>() > hi) {
      char range[96];
      std::snprintf(range, sizeof range, "%s%g, %g]", open_lo ? "(" : "[", lo, hi);
      Fail(path, std::string("must be a number in ") + range + ", got " + v.dump());
    }
    return v.get<double>();
  }

  void ParseBox(const ordered_json& v, SearchSpec* spec) const {
    if (!v.is_object() || v.empty()) {
      Fail("box",
           "must be a non-empty object: scenario path -> {\"uniform\": [a, b]}, "
           "{\"uniform_int\": [a, b]}, {\"choice\": [...]} or {\"choice\": \"edges\"}");
    }
    for (const auto& item : v.items()) {
      const std::string location = BoxKey(item.key());
      std::string why;
      if (!IsValidScenarioPath(item.key(), &why)) {
        Fail(location, "unknown scenario path (" + why + ")");
      }
      for (const DrawSpec& other : spec->box) {
        // A key below another ("faults[0]" and "faults[0].start") would be
        // overwritten or overwrite it.
        const std::string& a = other.path;
        const std::string& b = item.key();
        const std::string& shorter = a.size() < b.size() ? a : b;
        const std::string& longer = a.size() < b.size() ? b : a;
        if (longer.compare(0, shorter.size(), shorter) == 0 &&
            (longer[shorter.size()] == '.' || longer[shorter.size()] == '[')) {
          Fail(location, "overlaps the box key " + json(other.path).dump());
        }
      }
      DrawSpec d = ParseDrawSpec(item.key(), location, item.value(), spec->base, source_);
      if (d.kind == DrawKind::kNormal) {
        Fail(location + ".normal",
             "a search box needs bounds: uniform, uniform_int or choice (a normal draw has none)");
      }
      spec->box.push_back(std::move(d));
    }
  }

  void ParseObjective(const ordered_json& v, SearchObjective* objective) const {
    if (!v.is_object()) {
      Fail("objective",
           "must be an object {\"score\": …, \"sense\": \"minimize\" | \"maximize\", "
           "\"aggregate\": \"mean\" | \"worst\"}");
    }
    for (const auto& item : v.items()) {
      if (item.key() != "score" && item.key() != "sense" && item.key() != "aggregate") {
        Fail("objective." + item.key(), "unknown key (objective has score, sense, aggregate)");
      }
    }
    std::string names;
    for (ScoreKind k : kAllScores) names += std::string(names.empty() ? "" : ", ") + ToString(k);
    if (!v.contains("score")) Fail("objective.score", "required: one of " + names);
    const std::string score = String(v["score"], "objective.score");
    const std::optional<ScoreKind> kind = ScoreKindFromString(score);
    if (!kind) Fail("objective.score", "unknown score \"" + score + "\" (expected " + names + ")");
    objective->score = *kind;
    if (!v.contains("sense")) Fail("objective.sense", "required: \"minimize\" or \"maximize\"");
    const std::string sense = String(v["sense"], "objective.sense");
    if (sense == "minimize") {
      objective->sense = Sense::kMinimize;
    } else if (sense == "maximize") {
      objective->sense = Sense::kMaximize;
    } else {
      Fail("objective.sense", "expected \"minimize\" or \"maximize\", got \"" + sense + "\"");
    }
    if (v.contains("aggregate")) {
      const std::string aggregate = String(v["aggregate"], "objective.aggregate");
      if (aggregate == "mean") {
        objective->aggregate = Aggregate::kMean;
      } else if (aggregate == "worst") {
        objective->aggregate = Aggregate::kWorst;
      } else {
        Fail("objective.aggregate", "expected \"mean\" or \"worst\", got \"" + aggregate + "\"");
      }
    }
  }

  void ParseOptimizer(const ordered_json& v, OptimizerSpec* o) const {
    if (!v.is_object()) Fail("optimizer", "must be an object");
    for (const auto& item : v.items()) {
      const std::string& k = item.key();
      const std::string at = "optimizer." + k;
      if (k == "global" || k == "local") {
        const std::string name = String(item.value(), at);
        const auto& list = k == "global" ? kGlobalAlgorithms : kLocalAlgorithms;
        std::string names;
        for (const char* n : list) names += std::string(names.empty() ? "" : ", ") + n;
        if (std::find_if(std::begin(list), std::end(list),
                         [&](const char* n) { return name == n; }) == std::end(list)) {
          Fail(at, "unknown algorithm \"" + name + "\" (expected " + names + ")");
        }
        (k == "global" ? o->global : o->local) = name;
      } else if (k == "global_fraction") {
        o->global_fraction = NumberIn(item.value(), at, 0.0, 1.0, true);
      } else if (k == "local_arms") {
        o->local_arms = static_cast<int>(IntegerIn(item.value(), at, 1, kMaxArms));
      } else if (k == "local_step") {
        o->local_step = NumberIn(item.value(), at, 0.0, 1.0, true);
      } else {
        Fail(at,
             "unknown key (optimizer has global, local, global_fraction, local_arms, "
             "local_step)");
      }
    }
  }

  std::string source_, base_dir_;
  std::vector<std::string> sets_;
};

// --- Points ------------------------------------------------------------------

// The box as coordinates: the non-choice keys in box order (u in [0, 1]
// each) and the choice keys (the arm, mixed radix, the last key fastest).
struct Coordinates {
  std::vector<size_t> continuous;  // box indices of uniform / uniform_int keys
  std::vector<size_t> choice;      // box indices of choice / edges keys
};

Coordinates CoordinatesOf(const SearchSpec& spec) {
  Coordinates c;
  for (size_t i = 0; i < spec.box.size(); ++i) {
    (IsChoice(spec.box[i]) ? c.choice : c.continuous).push_back(i);
  }
  return c;
}

// The value of a non-choice key at u in [0, 1].
json ValueAt(const DrawSpec& d, double u) {
  u = std::clamp(u, 0.0, 1.0);
  if (d.kind == DrawKind::kUniform) return d.a + u * (d.b - d.a);
  // uniform_int: hi - lo + 1 equal cells of [0, 1]. The count is computed in
  // long double so that no int64 bounds overflow.
  const long double count = static_cast<long double>(d.hi) - static_cast<long double>(d.lo) + 1.0L;
  long double cell = std::floor(static_cast<long double>(u) * count);
  if (cell > count - 1.0L) cell = count - 1.0L;
  const long double x = static_cast<long double>(d.lo) + cell;
  return static_cast<int64_t>(
      std::clamp(x, static_cast<long double>(d.lo), static_cast<long double>(d.hi)));
}

// The values of a point of `arm` at coordinates u (one per continuous key).
std::vector<json> Decode(const SearchSpec& spec,
                         const Coordinates& c,
                         long long arm,
                         const std::vector<double>& u) {
  std::vector<json> values(spec.box.size());
  for (size_t k = 0; k < c.continuous.size(); ++k) {
    values[c.continuous[k]] = ValueAt(spec.box[c.continuous[k]], u[k]);
  }
  for (size_t k = c.choice.size(); k-- > 0;) {
    const DrawSpec& d = spec.box[c.choice[k]];
    const long long size = static_cast<long long>(d.choices.size());
    values[c.choice[k]] = d.choices[static_cast<size_t>(arm % size)];
    arm /= size;
  }
  return values;
}

// The arm of a point's choice values (random search points).
long long ArmOf(const SearchSpec& spec, const Coordinates& c, const std::vector<json>& values) {
  long long arm = 0;
  for (size_t k : c.choice) {
    const DrawSpec& d = spec.box[k];
    const auto it = std::find(d.choices.begin(), d.choices.end(), values[k]);
    arm = arm * static_cast<long long>(d.choices.size()) +
          static_cast<long long>(it - d.choices.begin());
  }
  return arm;
}

json ArmChoices(const SearchSpec& spec, const Coordinates& c, long long arm) {
  const std::vector<json> values =
      Decode(spec, c, arm, std::vector<double>(c.continuous.size(), 0.0));
  json out = json::object();
  for (size_t k : c.choice) out[spec.box[k].path] = values[k];
  return out;
}

std::string PointKey(const std::vector<json>& values) { return json(values).dump(); }

// --- Evaluation ----------------------------------------------------------------

struct TrialOutcomeOfPoint {
  bool ok = false;
  std::string error;
  double score = std::numeric_limits<double>::quiet_NaN();
};

// Replication r of a scenario (trial r of the point, with the search's
// seed): its score, or why there is none.
TrialOutcomeOfPoint RunReplication(const SearchSpec& spec,
                                   const Scenario& scenario,
                                   int r,
                                   TrialEvaluator* evaluator) {
  TrialOutcomeOfPoint out;
  const TrialRecord record = evaluator->Evaluate(TrialPoint{0, r, spec.seed}, scenario);
  if (record.status != TrialStatus::kCompleted) {
    out.error = record.error;
    return out;
  }
  out.score = ScoreOf(record.metrics.scores, spec.objective.score);
  out.ok = std::isfinite(out.score);
  if (!out.ok) out.error = "the score is not finite";
  return out;
}

double AggregateOf(const SearchObjective& o, const std::vector<double>& scores) {
  if (o.aggregate == Aggregate::kMean) {
    double sum = 0.0;
    for (double s : scores) sum += s;
    return sum / static_cast<double>(scores.size());
  }
  return o.sense == Sense::kMinimize ? *std::min_element(scores.begin(), scores.end())
                                     : *std::max_element(scores.begin(), scores.end());
}

// The scenario of a point, or the reason it has none.
bool PointScenario(const SearchSpec& spec,
                   const std::vector<json>& values,
                   Scenario* scenario,
                   std::string* error) {
  try {
    *scenario = ScenarioFromJson(SearchPointDocument(spec, values), spec.source);
    return true;
  } catch (const InputError& e) {
    *error = TrialErrorText(e);
    return false;
  }
}

// Evaluates one point on its R replications with `threads` threads.
SearchEvaluation EvaluatePoint(const SearchSpec& spec,
                               std::vector<json> values,
                               int threads,
                               TrialEvaluator* evaluator) {
  SearchEvaluation ev;
  ev.values = std::move(values);
  Scenario scenario;
  if (!PointScenario(spec, ev.values, &scenario, &ev.error)) {
    ev.valid = false;
    ev.value = std::numeric_limits<double>::quiet_NaN();
    return ev;
  }
  const int R = spec.replications;
  std::vector<TrialOutcomeOfPoint> outcomes(static_cast<size_t>(R));
  const int used = std::max(1, std::min(threads, R));
#pragma omp parallel for num_threads(used) schedule(dynamic, 1) if (used > 1)
  for (int r = 0; r < R; ++r)
    outcomes[static_cast<size_t>(r)] = RunReplication(spec, scenario, r, evaluator);
  for (const TrialOutcomeOfPoint& o : outcomes) {
    if (!o.ok && ev.valid) {
      ev.valid = false;
      ev.error = o.error;
    }
    ev.scores.push_back(o.score);
  }
  ev.value =
      ev.valid ? AggregateOf(spec.objective, ev.scores) : std::numeric_limits<double>::quiet_NaN();
  return ev;
}

// The value NLopt minimises.
double Minimised(const SearchObjective& o, const SearchEvaluation& ev) {
  if (!ev.valid) return kPenalty;
  return o.sense == Sense::kMinimize ? ev.value : -ev.value;
}

// --- The optimiser -------------------------------------------------------------

nlopt_algorithm AlgorithmOf(const std::string& name) {
  if (name == "crs2_lm") return NLOPT_GN_CRS2_LM;
  if (name == "isres") return NLOPT_GN_ISRES;
  if (name == "esch") return NLOPT_GN_ESCH;
  if (name == "direct_l") return NLOPT_GN_DIRECT_L;
  if (name == "sbplx") return NLOPT_LN_SBPLX;
  if (name == "neldermead") return NLOPT_LN_NELDERMEAD;
  if (name == "bobyqa") return NLOPT_LN_BOBYQA;
  if (name == "cobyla") return NLOPT_LN_COBYLA;
  throw std::invalid_argument("unknown NLopt algorithm " + name);
}

// What one arm has seen: its evaluations' values by point (the cache) and
// its best point so far.
struct ArmState {
  long long arm = 0;
  std::map<std::string, SearchEvaluation> cache;
  bool has_best = false;
  double best_minimised = kPenalty;
  std::vector<double> best_u;
  long long points = 0;  // distinct points evaluated
};

// One NLopt run on one arm with a budget of distinct points.
class ArmRun {
 public:
  ArmRun(const SearchSpec& spec,
         const Coordinates& coords,
         ArmState* state,
         TrialEvaluator* evaluator,
         int threads,
         long long budget,
         std::string phase)
      : spec_(spec),
        coords_(coords),
        state_(state),
        evaluator_(evaluator),
        threads_(threads),
        remaining_(budget),
        phase_(std::move(phase)) {}

  // Evaluates a point through the cache; false when the budget is spent.
  double Evaluate(const std::vector<double>& u) {
    ++callbacks_;
    std::vector<json> values = Decode(spec_, coords_, state_->arm, u);
    const std::string key = PointKey(values);
    const auto hit = state_->cache.find(key);
    if (hit != state_->cache.end()) {
      ++cache_hits_;
      return Minimised(spec_.objective, hit->second);
    }
    if (remaining_ <= 0) return kPenalty;
    SearchEvaluation ev = EvaluatePoint(spec_, std::move(values), threads_, evaluator_);
    ev.phase = phase_;
    ev.arm = state_->arm;
    --remaining_;
    ++state_->points;
    const double f = Minimised(spec_.objective, ev);
    if (ev.valid && (!state_->has_best || f < state_->best_minimised)) {
      state_->has_best = true;
      state_->best_minimised = f;
      state_->best_u = u;
    }
    state_->cache.emplace(key, ev);
    new_evaluations_.push_back(std::move(ev));
    return f;
  }

  // Runs `algorithm` from x0 (the arm's best, else the box's centre).
  void Optimise(const std::string& algorithm, uint64_t rng_seed, double initial_step) {
    const unsigned n = static_cast<unsigned>(coords_.continuous.size());
    if (n == 0) {
      Evaluate({});
      return;
    }
    if (remaining_ <= 0) return;
    nlopt_opt opt = nlopt_create(AlgorithmOf(algorithm), n);
    if (!opt) throw std::runtime_error("nlopt_create failed");
    opt_ = opt;
    const std::vector<double> lo(n, 0.0), hi(n, 1.0);
    nlopt_set_lower_bounds(opt, lo.data());
    nlopt_set_upper_bounds(opt, hi.data());
    nlopt_set_min_objective(opt, &ArmRun::Callback, this);
    // A cap on callbacks, cache hits included, so that a method stuck on a
    // plateau of integer points cannot loop: the budget is in distinct points.
    const long long cap = 20 * remaining_ + 50;
    nlopt_set_maxeval(opt, static_cast<int>(std::min<long long>(cap, 2'000'000'000)));
    callback_cap_ = callbacks_ + cap;
    const bool local =
        std::find_if(std::begin(kLocalAlgorithms), std::end(kLocalAlgorithms),
                     [&](const char* a) { return algorithm == a; }) != std::end(kLocalAlgorithms);
    if (local) {
      nlopt_set_initial_step1(opt, initial_step);
      nlopt_set_xtol_abs1(opt, 1e-6);
    } else if (algorithm != "direct_l") {
      // A population of about a third of the run (at least n + 1, at most
      // NLopt's default 10 (n + 1)): the rest evolves it.
      const long long pop = std::clamp<long long>(remaining_ / 3, n + 1, 10 * (n + 1));
      nlopt_set_population(opt, static_cast<unsigned>(pop));
    }
    std::vector<double> x = state_->has_best ? state_->best_u : std::vector<double>(n, 0.5);
    double f = 0.0;
    nlopt_srand(static_cast<unsigned long>(rng_seed));
    const nlopt_result status = nlopt_optimize(opt, x.data(), &f);
    nlopt_destroy(opt);
    opt_ = nullptr;
    if (status == NLOPT_INVALID_ARGS || status == NLOPT_OUT_OF_MEMORY) {
      throw std::runtime_error("NLopt " + algorithm + " failed (status " +
                               std::to_string(static_cast<int>(status)) + ")");
    }
  }

  std::vector<SearchEvaluation>& new_evaluations() { return new_evaluations_; }
  long long callbacks() const { return callbacks_; }
  long long cache_hits() const { return cache_hits_; }
  long long remaining() const { return remaining_; }

 private:
  static double Callback(unsigned n, const double* x, double* grad, void* data) {
    (void)grad;  // derivative-free algorithms only
    ArmRun* run = static_cast<ArmRun*>(data);
    const double f = run->Evaluate(std::vector<double>(x, x + n));
    if ((run->remaining_ <= 0 || run->callbacks_ >= run->callback_cap_) && run->opt_) {
      nlopt_force_stop(run->opt_);
    }
    return f;
  }

  const SearchSpec& spec_;
  const Coordinates& coords_;
  ArmState* state_;
  TrialEvaluator* evaluator_;
  int threads_;
  long long remaining_;
  std::string phase_;
  nlopt_opt opt_ = nullptr;
  long long callbacks_ = 0, cache_hits_ = 0, callback_cap_ = 0;
  std::vector<SearchEvaluation> new_evaluations_;
};

uint64_t RunSeed(uint64_t seed, uint64_t phase, uint64_t round, uint64_t arm) {
  return Mix64(Mix64(Mix64(Mix64(seed) ^ phase) ^ round) ^ arm);
}

// Appends a run's evaluations to the method's list, numbering them.
void Append(std::vector<SearchEvaluation>* from,
            SearchMethodResult* method,
            const SearchObjective& objective) {
  for (SearchEvaluation& ev : *from) {
    ev.index = static_cast<long long>(method->evaluations.size());
    if (ev.valid && (method->best < 0 ||
                     SearchBetter(objective, ev.value,
                                  method->evaluations[static_cast<size_t>(method->best)].value))) {
      method->best = ev.index;
    }
    ev.best = method->best < 0 ? ev.index : method->best;
    method->evaluations.push_back(std::move(ev));
  }
  from->clear();
}

// Arms ranked best first (arms without a valid point last, then by index).
std::vector<long long> Rank(std::vector<long long> arms, const std::vector<ArmState>& states) {
  std::stable_sort(arms.begin(), arms.end(), [&](long long a, long long b) {
    const ArmState& x = states[static_cast<size_t>(a)];
    const ArmState& y = states[static_cast<size_t>(b)];
    if (x.has_best != y.has_best) return x.has_best;
    if (!x.has_best) return a < b;
    if (x.best_minimised != y.best_minimised) return x.best_minimised < y.best_minimised;
    return a < b;
  });
  return arms;
}

SearchMethodResult RunOptimizer(const SearchSpec& spec,
                                int threads,
                                TrialEvaluator* evaluator,
                                bool progress) {
  SearchMethodResult method;
  const Coordinates coords = CoordinatesOf(spec);
  const long long arms = spec.arms();
  const long long points = spec.points();
  std::vector<ArmState> states(static_cast<size_t>(arms));
  for (long long a = 0; a < arms; ++a) states[static_cast<size_t>(a)].arm = a;
  const OptimizerSpec& o = spec.optimizer;
  const bool has_continuous = !coords.continuous.empty();

  // Global phase: successive halving over the arms. Without continuous keys
  // every arm is a single point: one round evaluates them all.
  long long global =
      has_continuous ? std::max<long long>(arms, std::llround(o.global_fraction * points)) : arms;
  global = std::min(global, points);
  int rounds = 1;
  while ((1LL << (rounds - 1)) < arms) ++rounds;  // ceil(log2 arms) + 1
  if (!has_continuous) rounds = 1;
  std::vector<long long> alive(static_cast<size_t>(arms));
  for (long long a = 0; a < arms; ++a) alive[static_cast<size_t>(a)] = a;
  long long used = 0;
  for (int round = 0; round < rounds && !alive.empty(); ++round) {
    // This round's share of the global points (the last takes the rest), at
    // least one point per arm alive.
    long long budget = round == rounds - 1 ? global - used : global / rounds;
    budget = std::max<long long>(budget, static_cast<long long>(alive.size()));
    budget = std::min(budget, points - used);
    const long long n_alive = static_cast<long long>(alive.size());
    // Arms in parallel when there are several (each point's replications then
    // run on the arm's thread), else the one arm's replications in parallel.
    const int outer = static_cast<int>(std::min<long long>(threads, n_alive));
    std::vector<std::unique_ptr<ArmRun>> runs(alive.size());
    for (size_t i = 0; i < alive.size(); ++i) {
      const long long share = budget / n_alive + (static_cast<long long>(i) < budget % n_alive);
      runs[i] = std::make_unique<ArmRun>(spec, coords, &states[static_cast<size_t>(alive[i])],
                                         evaluator, outer <= 1 ? threads : 1, share, "global");
    }
    if (outer <= 1) {
      for (size_t i = 0; i < runs.size(); ++i) {
        runs[i]->Optimise(
            o.global,
            RunSeed(spec.seed, 1, static_cast<uint64_t>(round), static_cast<uint64_t>(alive[i])),
            0.0);
      }
    } else {
      std::exception_ptr error;
      std::mutex error_mutex;
#pragma omp parallel for num_threads(outer) schedule(dynamic, 1)
      for (long long i = 0; i < n_alive; ++i) {
        try {
          runs[static_cast<size_t>(i)]->Optimise(
              o.global,
              RunSeed(spec.seed, 1, static_cast<uint64_t>(round),
                      static_cast<uint64_t>(alive[static_cast<size_t>(i)])),
              0.0);
        } catch (...) {
          std::lock_guard<std::mutex> lock(error_mutex);
          if (!error) error = std::current_exception();
        }
      }
      if (error) std::rethrow_exception(error);
    }
    json arms_json = json::array();
    long long round_points = 0;
    for (size_t i = 0; i < runs.size(); ++i) {
      const ArmState& s = states[static_cast<size_t>(alive[i])];
      const long long n = static_cast<long long>(runs[i]->new_evaluations().size());
      round_points += n;
      method.callbacks += runs[i]->callbacks();
      method.cache_hits += runs[i]->cache_hits();
      arms_json.push_back(
          {{"arm", alive[i]},
           {"choices", ArmChoices(spec, coords, alive[i])},
           {"points", n},
           {"best", s.has_best ? json(spec.objective.sense == Sense::kMinimize ? s.best_minimised
                                                                               : -s.best_minimised)
                               : json(nullptr)}});
      Append(&runs[i]->new_evaluations(), &method, spec.objective);
    }
    used += round_points;
    alive = Rank(alive, states);
    if (round < rounds - 1) alive.resize((alive.size() + 1) / 2);
    method.phases.push_back({{"phase", "global"},
                             {"round", round},
                             {"algorithm", o.global},
                             {"points", round_points},
                             {"arms", arms_json}});
    if (progress) {
      std::fprintf(stderr, "search: optimiser global round %d: %lld arms, %lld points\n", round,
                   n_alive, round_points);
    }
  }

  // Local phase: the best arms in turn, each from its best point, the step
  // halved at every pass, until the points run out.
  if (has_continuous && used < points) {
    std::vector<long long> all(static_cast<size_t>(arms));
    for (long long a = 0; a < arms; ++a) all[static_cast<size_t>(a)] = a;
    std::vector<long long> ranked = Rank(all, states);
    ranked.resize(static_cast<size_t>(std::min<long long>(o.local_arms, arms)));
    while (!ranked.empty() && !states[static_cast<size_t>(ranked.back())].has_best)
      ranked.pop_back();
    double step = o.local_step;
    json passes = json::array();
    long long local_points = 0;
    int pass = 0;
    while (used < points && !ranked.empty() && step >= 1e-4) {
      long long pass_points = 0;
      for (size_t i = 0; i < ranked.size() && used < points; ++i) {
        // The arms share what is left of the points; the last arm of the
        // last pass takes whatever remains.
        const long long share =
            std::max<long long>(1, (points - used) / static_cast<long long>(ranked.size() - i));
        ArmRun run(spec, coords, &states[static_cast<size_t>(ranked[i])], evaluator, threads, share,
                   "local");
        run.Optimise(
            o.local,
            RunSeed(spec.seed, 2, static_cast<uint64_t>(pass), static_cast<uint64_t>(ranked[i])),
            step);
        const long long n = static_cast<long long>(run.new_evaluations().size());
        method.callbacks += run.callbacks();
        method.cache_hits += run.cache_hits();
        Append(&run.new_evaluations(), &method, spec.objective);
        used += n;
        pass_points += n;
        passes.push_back({{"pass", pass}, {"arm", ranked[i]}, {"step", step}, {"points", n}});
      }
      local_points += pass_points;
      if (pass_points == 0 && step < 1e-3) break;
      step *= 0.5;
      ++pass;
    }
    method.phases.push_back({{"phase", "local"},
                             {"algorithm", o.local},
                             {"points", local_points},
                             {"arms", ranked},
                             {"passes", passes}});
    if (progress) {
      std::fprintf(stderr, "search: optimiser local phase: %lld points in %d passes\n",
                   local_points, pass + 1);
    }
  }
  return method;
}

// Random search: point k from the draws a sweep with random = box makes for
// trial k, skipping repeats, evaluated in parallel over (point, replication).
SearchMethodResult RunRandom(const SearchSpec& spec, int threads, TrialEvaluator* evaluator) {
  SearchMethodResult method;
  const Coordinates coords = CoordinatesOf(spec);
  SweepSpec draws;
  draws.source = spec.source;
  draws.base = spec.base;
  draws.seed = spec.seed;
  draws.random = spec.box;
  const long long points = spec.points();
  std::vector<std::vector<json>> chosen;
  std::map<std::string, bool> seen;
  const long long max_draws = 100 * points + 1000;
  for (long long k = 0; k < max_draws && static_cast<long long>(chosen.size()) < points; ++k) {
    std::vector<json> values = DrawValues(draws, static_cast<uint64_t>(k));
    ++method.callbacks;
    if (!seen.emplace(PointKey(values), true).second) {
      ++method.cache_hits;
      continue;
    }
    chosen.push_back(std::move(values));
  }
  const int R = spec.replications;
  const long long n = static_cast<long long>(chosen.size());
  std::vector<Scenario> scenarios(static_cast<size_t>(n));
  std::vector<std::string> errors(static_cast<size_t>(n));
  std::vector<char> valid(static_cast<size_t>(n), 0);
  for (long long i = 0; i < n; ++i) {
    valid[static_cast<size_t>(i)] =
        PointScenario(spec, chosen[static_cast<size_t>(i)], &scenarios[static_cast<size_t>(i)],
                      &errors[static_cast<size_t>(i)]);
  }
  std::vector<TrialOutcomeOfPoint> outcomes(static_cast<size_t>(n * R));
  const int used = std::max(1, threads);
#pragma omp parallel for num_threads(used) schedule(dynamic, 1)
  for (long long t = 0; t < n * R; ++t) {
    const size_t i = static_cast<size_t>(t / R);
    if (!valid[i]) continue;
    outcomes[static_cast<size_t>(t)] =
        RunReplication(spec, scenarios[i], static_cast<int>(t % R), evaluator);
  }
  std::vector<SearchEvaluation> evaluations;
  for (long long i = 0; i < n; ++i) {
    SearchEvaluation ev;
    ev.phase = "random";
    ev.values = std::move(chosen[static_cast<size_t>(i)]);
    ev.arm = ArmOf(spec, coords, ev.values);
    ev.valid = valid[static_cast<size_t>(i)];
    ev.error = errors[static_cast<size_t>(i)];
    if (ev.valid) {
      for (int r = 0; r < R; ++r) {
        const TrialOutcomeOfPoint& o = outcomes[static_cast<size_t>(i * R + r)];
        if (!o.ok && ev.valid) {
          ev.valid = false;
          ev.error = o.error;
        }
        ev.scores.push_back(o.score);
      }
    }
    ev.value = ev.valid ? AggregateOf(spec.objective, ev.scores)
                        : std::numeric_limits<double>::quiet_NaN();
    evaluations.push_back(std::move(ev));
  }
  Append(&evaluations, &method, spec.objective);
  return method;
}

json Number(double x) { return std::isfinite(x) ? json(x) : json(nullptr); }

json EvaluationJson(const SearchSpec& spec, const SearchEvaluation& ev) {
  json scores = json::array();
  for (double s : ev.scores) scores.push_back(Number(s));
  json out = {{"evaluation", ev.index}, {"phase", ev.phase},
              {"arm", ev.arm},          {"point", SearchPointJson(spec, ev.values)},
              {"valid", ev.valid},      {"score", Number(ev.value)},
              {"scores", scores}};
  if (!ev.error.empty()) out["error"] = ev.error;
  return out;
}

json MethodJson(const SearchSpec& spec, const SearchMethodResult& m) {
  const long long n = static_cast<long long>(m.evaluations.size());
  long long invalid = 0;
  for (const SearchEvaluation& ev : m.evaluations) invalid += ev.valid ? 0 : 1;
  return {{"evaluations", n},
          {"trials", n * spec.replications},
          {"invalid", invalid},
          {"callbacks", m.callbacks},
          {"cache_hits", m.cache_hits},
          {"wall_seconds", Number(m.wall_seconds)},
          {"best", m.best < 0 ? json(nullptr)
                              : EvaluationJson(spec, m.evaluations[static_cast<size_t>(m.best)])}};
}

}  // namespace

const char* ToString(Sense s) { return s == Sense::kMinimize ? "minimize" : "maximize"; }
const char* ToString(Aggregate a) { return a == Aggregate::kMean ? "mean" : "worst"; }

long long SearchSpec::arms() const {
  long long arms = 1;
  for (const DrawSpec& d : box) {
    if (!IsChoice(d)) continue;
    arms *= static_cast<long long>(d.choices.size());
    if (arms > kMaxArms) return arms;  // the parser refuses it
  }
  return arms;
}

bool LooksLikeSearch(const json& doc) {
  if (!doc.is_object()) return false;
  for (const char* key : {"box", "objective", "budget"}) {
    if (doc.contains(key)) return true;
  }
  return false;
}

SearchSpec SearchFromJson(const ordered_json& doc,
                          const std::string& source,
                          const std::string& base_dir,
                          const std::vector<std::string>& sets) {
  return SearchParser(source, base_dir, sets).Parse(doc);
}

SearchSpec LoadSearch(const std::string& file, const std::vector<std::string>& sets) {
  // ReadJsonFile reports missing files, syntax errors and duplicate keys; the
  // second parse keeps the box's key order.
  ReadJsonFile(file);
  std::ifstream in(file, std::ios::binary);
  const std::string text{std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
  const ordered_json doc = ordered_json::parse(text);
  const std::filesystem::path path = std::filesystem::absolute(file).lexically_normal();
  SearchSpec spec = SearchFromJson(doc, file, path.parent_path().string(), sets);
  spec.file_path = path.string();
  return spec;
}

json SearchPointDocument(const SearchSpec& spec, const std::vector<json>& values) {
  json doc = spec.base;
  for (size_t i = 0; i < spec.box.size(); ++i) {
    try {
      SetScenarioPath(&doc, spec.box[i].path, values[i], spec.source);
    } catch (const InputError& e) {
      throw InputError(spec.source, BoxKey(spec.box[i].path),
                       "cannot set " + spec.box[i].path + ": " + e.message());
    }
  }
  return doc;
}

json SearchPointJson(const SearchSpec& spec, const std::vector<json>& values) {
  json point = json::object();
  for (size_t i = 0; i < spec.box.size(); ++i) point[spec.box[i].path] = values[i];
  return point;
}

void ValidateSearch(const SearchSpec& spec) {
  // Every key at its midpoint (a choice at its first value), then each key at
  // each bound and choice with the others there.
  std::vector<json> typical;
  for (const DrawSpec& d : spec.box) {
    if (d.kind == DrawKind::kUniform) {
      typical.emplace_back(0.5 * d.a + 0.5 * d.b);
    } else if (d.kind == DrawKind::kUniformInt) {
      typical.push_back(ValueAt(d, 0.5));
    } else {
      typical.push_back(d.choices.front());
    }
  }
  // The box key that wrote at or above a scenario path, if any.
  const auto covering = [&](const std::string& scenario_path) -> const DrawSpec* {
    for (const DrawSpec& d : spec.box) {
      if (scenario_path.compare(0, d.path.size(), d.path) == 0 &&
          (scenario_path.size() == d.path.size() || scenario_path[d.path.size()] == '.' ||
           scenario_path[d.path.size()] == '[')) {
        return &d;
      }
    }
    return nullptr;
  };
  std::string with_sets;
  for (const std::string& set : spec.sets)
    with_sets += (with_sets.empty() ? " (after --set " : ", ") + set;
  if (!with_sets.empty()) with_sets += ")";
  const auto check = [&](const std::vector<json>& values, const std::string& location,
                         const std::string& what) {
    try {
      ScenarioFromJson(SearchPointDocument(spec, values), "scenario");
    } catch (const InputError& e) {
      const std::string problem = (e.json_path().empty() ? "" : e.json_path() + ": ") + e.message();
      // A problem outside every box key is the base scenario's, whatever
      // value the box takes.
      if (!e.json_path().empty() && !covering(e.json_path())) {
        throw InputError(spec.source, "scenario",
                         "the base scenario" + with_sets + " is invalid: " + problem);
      }
      throw InputError(spec.source, location, what + " makes the scenario invalid: " + problem);
    }
  };
  check(typical, "box", "the box at its midpoints");
  for (size_t i = 0; i < spec.box.size(); ++i) {
    const DrawSpec& d = spec.box[i];
    const std::string at = BoxKey(d.path) + "." + DrawKindName(d.kind);
    std::vector<std::pair<json, std::string>> probes;
    if (d.kind == DrawKind::kUniform) {
      probes = {{json(d.a), Index(at, 0)}, {json(d.b), Index(at, 1)}};
    } else if (d.kind == DrawKind::kUniformInt) {
      probes = {{json(d.lo), Index(at, 0)}, {json(d.hi), Index(at, 1)}};
    } else if (d.kind == DrawKind::kChoice) {
      for (size_t k = 0; k < d.choices.size(); ++k) probes.emplace_back(d.choices[k], Index(at, k));
    } else {
      for (const json& edge : d.choices)
        probes.emplace_back(edge, at + " (edge " + edge.dump() + ")");
    }
    for (const auto& [value, location] : probes) {
      std::vector<json> values = typical;
      values[i] = value;
      check(values, location, "the value " + value.dump());
    }
  }
}

bool SearchBetter(const SearchObjective& objective, double a, double b) {
  return objective.sense == Sense::kMinimize ? a < b : a > b;
}

SearchResult RunSearch(const SearchSpec& spec, const SearchRunOptions& options) {
  SearchResult result;
  const int threads = options.threads > 0 ? options.threads : omp_get_max_threads();
  result.threads = threads;
  TrialEvaluator evaluator;
  auto start = std::chrono::steady_clock::now();
  result.optimizer = RunOptimizer(spec, threads, &evaluator, options.progress);
  auto now = std::chrono::steady_clock::now();
  result.optimizer.wall_seconds = std::chrono::duration<double>(now - start).count();
  if (options.progress) {
    std::fprintf(stderr, "search: optimiser %zu points in %.1f s; random search...\n",
                 result.optimizer.evaluations.size(), result.optimizer.wall_seconds);
  }
  start = now;
  result.random = RunRandom(spec, threads, &evaluator);
  result.random.wall_seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

WorstCase FindWorstCase(const SearchSpec& spec, const SearchResult& result) {
  WorstCase w;
  const SearchEvaluation* opt =
      result.optimizer.best < 0
          ? nullptr
          : &result.optimizer.evaluations[static_cast<size_t>(result.optimizer.best)];
  const SearchEvaluation* rnd =
      result.random.best < 0 ? nullptr
                             : &result.random.evaluations[static_cast<size_t>(result.random.best)];
  if (opt && (!rnd || !SearchBetter(spec.objective, rnd->value, opt->value))) {
    w.method = "optimizer";
    w.evaluation = opt;
  } else if (rnd) {
    w.method = "random";
    w.evaluation = rnd;
  }
  if (w.evaluation) {
    const std::vector<double>& s = w.evaluation->scores;
    for (size_t r = 1; r < s.size(); ++r) {
      if (SearchBetter(spec.objective, s[r], s[static_cast<size_t>(w.replication)])) {
        w.replication = static_cast<int>(r);
      }
    }
  }
  return w;
}

ordered_json SearchTrialLine(const SearchSpec& spec,
                             const json& scenario_document,
                             const TrialRecord& record) {
  SweepSpec one;
  one.source = spec.source;
  one.file_path = spec.file_path;
  one.base = scenario_document;
  one.base_source = spec.base_source;
  one.seed = spec.seed;
  one.trials = spec.replications;
  one.grids.emplace_back();
  TrialRecord r = record;
  r.cell = 0;
  return TrialLineJson(one, r);
}

SearchFiles SearchFilesFor(const std::string& result_file) {
  std::string stem = result_file;
  if (stem.size() > 5 && stem.compare(stem.size() - 5, 5, ".json") == 0) {
    stem.resize(stem.size() - 5);
  }
  SearchFiles f;
  f.result = result_file;
  f.scenario = stem + ".worst.json";
  f.trial = stem + ".worst_trial.jsonl";
  f.history = stem + ".history.jsonl";
  return f;
}

json SearchResultJson(const SearchSpec& spec,
                      const SearchResult& result,
                      const SearchFiles& files,
                      const WorstCaseReplay& replay,
                      double wall_seconds) {
  const auto base_name = [](const std::string& f) {
    return std::filesystem::path(f).filename().string();
  };
  json optimizer = MethodJson(spec, result.optimizer);
  optimizer["global"] = spec.optimizer.global;
  optimizer["local"] = spec.optimizer.local;
  optimizer["global_fraction"] = spec.optimizer.global_fraction;
  optimizer["local_arms"] = spec.optimizer.local_arms;
  optimizer["local_step"] = spec.optimizer.local_step;
  optimizer["phases"] = result.optimizer.phases;
  const json random = MethodJson(spec, result.random);

  json comparison = {{"winner", nullptr}, {"advantage", nullptr}};
  const bool have_opt = result.optimizer.best >= 0, have_rnd = result.random.best >= 0;
  if (have_opt && have_rnd) {
    const double a = result.optimizer.evaluations[static_cast<size_t>(result.optimizer.best)].value;
    const double b = result.random.evaluations[static_cast<size_t>(result.random.best)].value;
    comparison["winner"] = SearchBetter(spec.objective, a, b)   ? "optimizer"
                           : SearchBetter(spec.objective, b, a) ? "random"
                                                                : "tie";
    // Positive: the optimiser found the more extreme score.
    comparison["advantage"] = Number(spec.objective.sense == Sense::kMinimize ? b - a : a - b);
  } else if (have_opt || have_rnd) {
    comparison["winner"] = have_opt ? "optimizer" : "random";
  }

  const WorstCase w = FindWorstCase(spec, result);
  json worst = nullptr;
  if (w.evaluation) {
    worst = {
        {"method", w.method},
        {"evaluation", w.evaluation->index},
        {"score", Number(w.evaluation->value)},
        {"point", SearchPointJson(spec, w.evaluation->values)},
        {"replication", w.replication},
        {"trial_score", Number(w.evaluation->scores[static_cast<size_t>(w.replication)])},
        {"replayed_score", Number(replay.score)},
        {"reproduced", replay.score == w.evaluation->scores[static_cast<size_t>(w.replication)]},
        {"seed", spec.seed},
        {"scenario_file", base_name(files.scenario)},
        {"trial_file", base_name(files.trial)},
        {"metrics", TrialMetricsJson(replay.record.metrics)}};
  }
  json meta = MetaJson(result.threads, wall_seconds, spec.seed);
  meta["nlopt_version"] = NloptVersion();
  return {{"schema", kSearchSchema},
          {"meta", meta},
          {"search", spec.as_given},
          {"overrides",
           {{"set", spec.sets}, {"seed", spec.seed_overridden ? json(spec.seed) : json(nullptr)}}},
          {"base_scenario", spec.base},
          {"objective",
           {{"score", ToString(spec.objective.score)},
            {"sense", ToString(spec.objective.sense)},
            {"aggregate", ToString(spec.objective.aggregate)},
            {"replications", spec.replications}}},
          {"budget", {{"trials", spec.budget}, {"points", spec.points()}, {"arms", spec.arms()}}},
          {"optimizer", optimizer},
          {"random", random},
          {"comparison", comparison},
          {"worst_case", worst},
          {"history_file", base_name(files.history)}};
}

std::vector<ordered_json> SearchHistoryLines(const SearchSpec& spec, const SearchResult& result) {
  std::vector<ordered_json> lines;
  for (const auto& [name, method] :
       {std::pair<const char*, const SearchMethodResult*>{"optimizer", &result.optimizer},
        std::pair<const char*, const SearchMethodResult*>{"random", &result.random}}) {
    for (const SearchEvaluation& ev : method->evaluations) {
      const SearchEvaluation& best = method->evaluations[static_cast<size_t>(ev.best)];
      ordered_json line;
      line["schema"] = kSearchHistorySchema;
      line["method"] = name;
      line["evaluation"] = ev.index;
      line["trials"] = (ev.index + 1) * spec.replications;
      line["phase"] = ev.phase;
      line["arm"] = ev.arm;
      line["point"] = ordered_json(SearchPointJson(spec, ev.values));
      line["valid"] = ev.valid;
      if (!ev.error.empty()) line["error"] = ev.error;
      line["score"] = ordered_json(Number(ev.value));
      ordered_json scores = ordered_json::array();
      for (double s : ev.scores) scores.push_back(ordered_json(Number(s)));
      line["scores"] = scores;
      line["best_score"] = ordered_json(best.valid ? Number(best.value) : json(nullptr));
      line["best_evaluation"] = best.valid ? ordered_json(ev.best) : ordered_json(nullptr);
      lines.push_back(std::move(line));
    }
  }
  return lines;
}

std::string SearchSummaryText(const json& r) {
  std::ostringstream text;
  char line[512];
  const json& o = r["objective"];
  std::snprintf(line, sizeof line,
                "search: %s %s (%s of %d replication(s)); %lld trials per method\n",
                o["sense"].get<std::string>().c_str(), o["score"].get<std::string>().c_str(),
                o["aggregate"].get<std::string>().c_str(), o["replications"].get<int>(),
                r["budget"]["trials"].get<long long>());
  text << line;
  for (const char* name : {"optimizer", "random"}) {
    const json& m = r[name];
    std::string best = "no valid point";
    if (!m["best"].is_null()) {
      best = "best " +
             (m["best"]["score"].is_null() ? std::string("null") : m["best"]["score"].dump()) +
             " at " + m["best"]["point"].dump();
    }
    std::snprintf(line, sizeof line, "  %-9s %lld points (%lld cached), %.1f s: %s\n", name,
                  m["evaluations"].get<long long>(), m["cache_hits"].get<long long>(),
                  m["wall_seconds"].is_null() ? 0.0 : m["wall_seconds"].get<double>(),
                  best.c_str());
    text << line;
  }
  const json& c = r["comparison"];
  if (!c["winner"].is_null()) {
    text << "  winner: " << c["winner"].get<std::string>();
    if (!c["advantage"].is_null()) text << " (advantage " << c["advantage"].dump() << ")";
    text << "\n";
  }
  const json& w = r["worst_case"];
  if (!w.is_null()) {
    text << "  worst case (" << w["method"].get<std::string>() << "): replication "
         << w["replication"].get<int>() << " score " << w["trial_score"].dump() << ", replayed "
         << w["replayed_score"].dump() << (w["reproduced"].get<bool>() ? "" : " -- NOT REPRODUCED")
         << "\n";
  }
  return text.str();
}

std::string NloptVersion() {
  int major = 0, minor = 0, bugfix = 0;
  nlopt_version(&major, &minor, &bugfix);
  return std::to_string(major) + "." + std::to_string(minor) + "." + std::to_string(bugfix);
}

}  // namespace usvdmpc
