// Running a search (search.h): the points as coordinates and arms, their
// evaluation on R replications through the one trial evaluator
// (mc/evaluator.h), the optimiser's global and local phases (NLopt) and the
// random search at the same budget.
#include "usvdmpc/search/search.h"

#include <nlopt.h>
#include <omp.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <mutex>
#include <stdexcept>
#include <utility>

#include "search/search_internal.h"
#include "usvdmpc/base/rng.h"
#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/evaluator.h"
#include "usvdmpc/sim/simulation.h"

namespace usvdmpc {

using nlohmann::json;

namespace {

using internal::IsChoice;
using internal::ValueAt;

// A value the penalised objective never beats: scores are bounded by
// tolerance - diverged below and the run's steps above.
constexpr double kPenalty = 1e10;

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

}  // namespace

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

}  // namespace usvdmpc
