// Worst-case search (search.h): strict validation of search files, results
// independent of the thread count, random search drawing what a sweep draws,
// and the optimiser finding a known worst case at least as well as random
// search on a cheap scenario.
#include "usvdmpc/search/search.h"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/meta.h"
#include "search/search_internal.h"

namespace usvdmpc {
namespace {

using nlohmann::json;
using nlohmann::ordered_json;

// 20 steps of the paper scenario with a ramp on 2->4 that never ends in the
// run: under the threshold detector (sigma 0.5) a ramp of magnitude m >= 0.5
// is declared on its first message, one below 0.5 never; the damage grows
// with m and with the steps it runs, so the worst undetected ramp starts as
// early as the box allows with m just below sigma.
ordered_json CheapSearch() {
  return ordered_json::parse(R"({
    "name": "cheap",
    "scenario": {"name": "cheap", "steps": 20,
                 "faults": [{"type": "ramp", "link": [2, 4], "start": 8, "end": 20, "magnitude": 0.1}]},
    "box": {"faults[0].start": {"uniform_int": [8, 12]},
            "faults[0].magnitude": {"uniform": [0.0, 1.0]}},
    "objective": {"score": "stealth_margin", "sense": "minimize"},
    "budget": 60,
    "seed": 7
  })");
}

SearchSpec Parse(const ordered_json& doc) { return SearchFromJson(doc, "s.json", "."); }

// The JSON path of the InputError a document raises ("" when none).
std::string ErrorPath(const ordered_json& doc) {
  try {
    ValidateSearch(Parse(doc));
  } catch (const InputError& e) {
    EXPECT_EQ(e.file(), "s.json");
    return e.json_path();
  }
  return "";
}

TEST(SearchTest, ValidationNamesTheJsonPath) {
  EXPECT_EQ(ErrorPath(CheapSearch()), "");
  const auto with = [](const std::string& patch) {
    ordered_json doc = CheapSearch();
    doc.merge_patch(ordered_json::parse(patch));
    return doc;
  };
  EXPECT_EQ(ErrorPath(with(R"({"trials": 5})")), "trials");  // unknown key
  EXPECT_EQ(ErrorPath(with(R"({"budget": "60"})")), "budget");
  EXPECT_EQ(ErrorPath(with(R"({"budget": 0})")), "budget");
  EXPECT_EQ(ErrorPath(with(R"({"seed": -1})")), "seed");
  EXPECT_EQ(ErrorPath(with(R"({"replications": 61})")), "replications");
  EXPECT_EQ(ErrorPath(with(R"({"objective": {"score": "robustness"}})")), "objective.score");
  EXPECT_EQ(ErrorPath(with(R"({"objective": {"sense": "minimise"}})")), "objective.sense");
  EXPECT_EQ(ErrorPath(with(R"({"objective": {"aggregate": "median"}})")), "objective.aggregate");
  EXPECT_EQ(ErrorPath(with(R"({"objective": {"weight": 1}})")), "objective.weight");
  EXPECT_EQ(ErrorPath(with(R"({"optimizer": {"global": "annealing"}})")), "optimizer.global");
  EXPECT_EQ(ErrorPath(with(R"({"optimizer": {"global_fraction": 0}})")),
            "optimizer.global_fraction");
  EXPECT_EQ(ErrorPath(with(R"({"optimizer": {"restarts": 3}})")), "optimizer.restarts");
  EXPECT_EQ(ErrorPath(with(R"({"box": {"faults[0].strat": {"uniform": [0, 1]}}})")),
            "box[\"faults[0].strat\"]");
  EXPECT_EQ(ErrorPath(with(R"({"box": {"pv.sigma": {"normal": [0.5, 0.1]}}})")),
            "box[\"pv.sigma\"].normal");
  EXPECT_EQ(ErrorPath(with(R"({"box": {"faults[0].magnitude": {"uniform": [1, 0]}}})")),
            "box[\"faults[0].magnitude\"].uniform");
  // Out of range at a bound: a negative onset.
  EXPECT_EQ(ErrorPath(with(R"({"box": {"faults[0].start": {"uniform_int": [-3, 12]}}})")),
            "box[\"faults[0].start\"].uniform_int[0]");
  // A choice that makes the scenario invalid.
  EXPECT_EQ(ErrorPath(with(R"({"box": {"faults[0].type": {"choice": ["ramp", "warp"]}}})")),
            "box[\"faults[0].type\"].choice[1]");
  // Keys that overwrite each other.
  EXPECT_EQ(ErrorPath(with(R"({"box": {"faults[0]": {"choice": [{}]}}})")), "box[\"faults[0]\"]");
  // Too few points to try each of the 6 edges twice.
  ordered_json few = with(R"({"budget": 11})");
  few["box"]["faults[0].link"] = {{"choice", "edges"}};
  EXPECT_EQ(ErrorPath(few), "budget");
}

TEST(SearchTest, ANonObjectIsRefused) {
  EXPECT_THROW(Parse(ordered_json::array()), InputError);
  EXPECT_TRUE(LooksLikeSearch(json(CheapSearch())));
  EXPECT_FALSE(LooksLikeSearch(json::parse(R"({"scenario": "x.json", "seed": 1, "trials": 2})")));
}

TEST(SearchTest, IntegerKeysAreRoundedNeverFractional) {
  const SearchResult r = RunSearch(Parse(CheapSearch()), {.threads = 2});
  for (const auto* m : {&r.optimizer, &r.random}) {
    for (const SearchEvaluation& ev : m->evaluations) {
      ASSERT_TRUE(ev.values[0].is_number_integer()) << ev.values[0];
      EXPECT_GE(ev.values[0].get<int>(), 8);
      EXPECT_LE(ev.values[0].get<int>(), 12);
    }
  }
}

TEST(SearchTest, OptimiserFindsTheKnownWorstCaseAtLeastAsWellAsRandomSearch) {
  const SearchSpec spec = Parse(CheapSearch());
  const SearchResult r = RunSearch(spec, {.threads = 2});
  ASSERT_GE(r.optimizer.best, 0);
  ASSERT_GE(r.random.best, 0);
  const SearchEvaluation& opt = r.optimizer.evaluations[static_cast<size_t>(r.optimizer.best)];
  const SearchEvaluation& rnd = r.random.evaluations[static_cast<size_t>(r.random.best)];
  EXPECT_LE(r.optimizer.evaluations.size(), 60u);
  EXPECT_EQ(r.random.evaluations.size(), 60u);
  // The known optimum: the earliest onset, magnitude just below sigma.
  EXPECT_EQ(opt.values[0], 8);
  EXPECT_GE(opt.values[1].get<double>(), 0.45);
  EXPECT_LT(opt.values[1].get<double>(), 0.5);
  EXPECT_LE(opt.value, rnd.value);
  EXPECT_LT(opt.value, 0.0);  // it broke the formation unseen
  // The worst case is the optimiser's, replication 0.
  const WorstCase w = FindWorstCase(spec, r);
  EXPECT_EQ(w.evaluation, &opt);
  EXPECT_EQ(w.replication, 0);
}

TEST(SearchTest, RandomSearchDrawsWhatASweepOfTheBoxDraws) {
  const SearchSpec spec = Parse(CheapSearch());
  SweepSpec sweep;
  sweep.seed = spec.seed;
  sweep.random = spec.box;
  const SearchResult r = RunSearch(spec, {.threads = 2});
  for (size_t k = 0; k < 5; ++k) {
    EXPECT_EQ(json(r.random.evaluations[k].values), json(DrawValues(sweep, k)));
  }
}

// Gusts make the replications differ; two links make two arms, raced in
// parallel on two threads and in turn on one.
ordered_json NoisySearch() {
  ordered_json doc = CheapSearch();
  doc["scenario"]["disturbance"] = {{"gust", {{"std", 0.01}}}};
  doc["box"]["faults[0].link"] = {{"choice", {{2, 4}, {3, 6}}}};
  doc["box"]["faults[0].magnitude"] = {{"uniform", {0.2, 0.8}}};
  doc["replications"] = 2;
  doc["budget"] = 24;
  return doc;
}

TEST(SearchTest, SameSeedSameResultOnOneAndTwoThreads) {
  const SearchSpec spec = Parse(NoisySearch());
  const SearchResult one = RunSearch(spec, {.threads = 1});
  const SearchResult two = RunSearch(spec, {.threads = 2});
  bool replications_differ = false;
  for (const auto& [a, b] :
       {std::pair{&one.optimizer, &two.optimizer}, std::pair{&one.random, &two.random}}) {
    ASSERT_EQ(a->evaluations.size(), b->evaluations.size());
    EXPECT_EQ(a->best, b->best);
    for (size_t i = 0; i < a->evaluations.size(); ++i) {
      const SearchEvaluation& x = a->evaluations[i];
      const SearchEvaluation& y = b->evaluations[i];
      EXPECT_EQ(json(x.values), json(y.values)) << i;
      EXPECT_EQ(x.scores, y.scores) << i;
      EXPECT_EQ(x.phase, y.phase) << i;
      ASSERT_EQ(x.scores.size(), 2u);
      replications_differ |= x.scores[0] != x.scores[1];
    }
  }
  EXPECT_TRUE(replications_differ);
  const SearchFiles files = SearchFilesFor("r.json");
  EXPECT_EQ(SearchHistoryLines(spec, one).size(),
            one.optimizer.evaluations.size() + one.random.evaluations.size());
  EXPECT_EQ(files.scenario, "r.worst.json");
  EXPECT_EQ(files.trial, "r.worst_trial.jsonl");
  EXPECT_EQ(files.history, "r.history.jsonl");
}

TEST(SearchTest, ChoiceOnlyBoxesAreEnumerated) {
  ordered_json doc = CheapSearch();
  doc["box"] = {{"faults[0].link", {{"choice", "edges"}}}};
  doc["budget"] = 12;
  const SearchSpec spec = Parse(doc);
  EXPECT_EQ(spec.arms(), 6);
  const SearchResult r = RunSearch(spec, {.threads = 2});
  EXPECT_EQ(r.optimizer.evaluations.size(), 6u);  // each edge once
  EXPECT_LE(r.random.evaluations.size(), 6u);     // never the same edge twice
  ASSERT_GE(r.optimizer.best, 0);
  ASSERT_GE(r.random.best, 0);
  EXPECT_LE(r.optimizer.evaluations[static_cast<size_t>(r.optimizer.best)].value,
            r.random.evaluations[static_cast<size_t>(r.random.best)].value);
}

// The result's `meta` is the one block of every output (mc/meta.h) with
// the NLopt version on top.
TEST(SearchTest, ResultMetaIsTheCommonMetaWithTheNloptVersion) {
  const SearchSpec spec = Parse(CheapSearch());
  SearchResult none;
  none.threads = 3;
  const json doc = SearchResultJson(spec, none, SearchFilesFor("r.json"), WorstCaseReplay(), 2.5);
  json expected = MetaJson(3, 2.5, spec.seed);
  expected["nlopt_version"] = NloptVersion();
  EXPECT_EQ(doc["meta"], expected);
  EXPECT_TRUE(doc["meta"]["allocator"].is_string());
  EXPECT_TRUE(doc["worst_case"].is_null());
}

}  // namespace
}  // namespace usvdmpc
