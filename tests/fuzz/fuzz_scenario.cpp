// fuzz_scenario: arbitrary text through rectify::parse_scenario and
// rectify::parse_controller_config (scenario/src/, toml++): the scenario
// reader every program uses and the bridge-mode controller's configuration.
//
// Findings: a crash or sanitizer report, an exception other than
// ScenarioError (every bad input must be a message naming the key), and a
// scenario that to_toml() cannot hand on: its TOML must parse back, and
// reach a fixed point after one round (doubles are written with 17 digits;
// the first round may still normalise, e.g. -0 to 0).
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <exception>
#include <string>

#include "rectify_scenario/controller_config.hpp"
#include "rectify_scenario/scenario.hpp"

namespace {

[[noreturn]] void finding(const char* what, const std::string& detail) {
  std::fprintf(stderr, "fuzz_scenario: %s: %s\n", what, detail.c_str());
  std::abort();
}

}  // namespace

// The same contract for a controller configuration.
void controller_config(const std::string& text) {
  rectify::ControllerConfig c;
  try {
    c = rectify::parse_controller_config(text, "fuzz.toml");
  } catch (const rectify::ScenarioError&) {
    return;
  } catch (const std::exception& e) {
    finding("an exception that is not a ScenarioError (controller config)", e.what());
  }
  const std::string once = rectify::to_toml(c);
  try {
    const std::string twice = rectify::to_toml(rectify::parse_controller_config(once, "to_toml"));
    const std::string thrice = rectify::to_toml(rectify::parse_controller_config(twice, "to_toml"));
    if (twice != thrice)
      finding("to_toml (controller config) does not reach a fixed point", twice + "\n---\n" + thrice);
  } catch (const std::exception& e) {
    finding("to_toml of an accepted controller config does not parse back", std::string(e.what()) + "\n" + once);
  }
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  controller_config(text);
  rectify::Scenario s;
  try {
    s = rectify::parse_scenario(text, "fuzz.toml");
  } catch (const rectify::ScenarioError&) {
    return 0;  // refused with a message: what a bad file should get
  } catch (const std::exception& e) {
    finding("an exception that is not a ScenarioError", e.what());
  }
  const std::string once = rectify::to_toml(s);
  try {
    const std::string twice = rectify::to_toml(rectify::parse_scenario(once, "to_toml"));
    const std::string thrice = rectify::to_toml(rectify::parse_scenario(twice, "to_toml"));
    if (twice != thrice) finding("to_toml does not reach a fixed point", twice + "\n---\n" + thrice);
  } catch (const std::exception& e) {
    finding("to_toml of an accepted scenario does not parse back", std::string(e.what()) + "\n" + once);
  }
  return 0;
}
