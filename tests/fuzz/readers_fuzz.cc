// libFuzzer target of the three readers of untrusted text: a scenario file
// (ParseJsonText + ScenarioFromJson), a sweep file (ParseOrderedJsonText +
// SweepFromJson + ValidateSweep) and a trials.jsonl line (ReplayFromLine).
// Every input goes through all three. Bad input must be an InputError: any
// other exception, a crash or a sanitizer report is a finding. A scenario
// that loads must also survive the round trip through its resolved form,
// and every document must serialise (valid UTF-8).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

#include <nlohmann/json.hpp>

#include "usvdmpc/io/scenario_io.h"
#include "usvdmpc/mc/sweep.h"

namespace {

// A finding that is no crash: abort, so that libFuzzer keeps the input.
[[noreturn]] void Finding(const char* what) {
  std::fprintf(stderr, "readers_fuzz: %s\n", what);
  std::abort();
}

void ScenarioReader(const std::string& text) {
  usvdmpc::Scenario scenario;
  try {
    scenario = usvdmpc::ScenarioFromJson(usvdmpc::ParseJsonText(text, "fuzz.json"), "fuzz.json");
  } catch (const usvdmpc::InputError&) {
    return;
  }
  const nlohmann::json resolved = usvdmpc::ScenarioToJson(scenario);
  try {
    const usvdmpc::Scenario again = usvdmpc::ScenarioFromJson(resolved, "resolved");
    if (usvdmpc::ScenarioToJson(again) != resolved) Finding("the resolved scenario changed on reload");
  } catch (const usvdmpc::InputError& e) {
    std::fprintf(stderr, "%s\n", e.what());
    Finding("the resolved form of a valid scenario is refused");
  }
  (void)resolved.dump();  // throws on invalid UTF-8
}

void SweepReader(const std::string& text) {
  try {
    const usvdmpc::SweepSpec spec = usvdmpc::SweepFromJson(
        usvdmpc::ParseOrderedJsonText(text, "fuzz_sweep.json"), "fuzz_sweep.json",
        USVDMPC_EXPERIMENTS_DIR);
    (void)usvdmpc::SweepHash(spec);
    // Validation builds every cell's scenario per probed draw: bounded here so
    // that a million-cell grid is work, not a hang the fuzzer reports.
    const long long probes = usvdmpc::CellCount(spec) * (1 + 2 * static_cast<long long>(spec.random.size()));
    if (probes > 200) return;
    usvdmpc::ValidateSweep(spec);
    for (long long cell = 0; cell < usvdmpc::CellCount(spec); ++cell) {
      const usvdmpc::TrialDocument trial = usvdmpc::MakeTrialDocument(spec, cell, 0);
      (void)usvdmpc::CellParams(spec, cell).dump();
      try {
        usvdmpc::ScenarioFromJson(trial.scenario, "trial");
      } catch (const usvdmpc::InputError&) {
        // jointly invalid draws: counted as invalid trials by a sweep
      }
    }
  } catch (const usvdmpc::InputError&) {
  }
}

void TrialsLineReader(const std::string& text) {
  const std::string line = text.substr(0, text.find('\n'));
  try {
    const usvdmpc::ReplayTrial replay = usvdmpc::ReplayFromLine(line, "fuzz.jsonl:1");
    (void)replay.document.dump();
  } catch (const usvdmpc::InputError&) {
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  ScenarioReader(text);
  SweepReader(text);
  TrialsLineReader(text);
  return 0;
}
