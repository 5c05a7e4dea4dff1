// Correctness of the micro-benchmark kernels (what they time is the right computation); speed
// is never asserted here.
#include <gtest/gtest.h>

#include <algorithm>

#include "gaintune/bench/micro.h"
#include "gaintune/io/problem_file.h"

namespace gaintune::bench {
namespace {

Problem Paper() { return io::LoadProblemFile(std::string(GAINTUNE_SOURCE_DIR) + "/problems/kubota-m110x.json"); }

TEST(MicroKernels, TimesTheProductLoopAndTheNamedKernels) {
  const Problem p = Paper();
  MicroKernels k(p);
  // Paper loop with the 8-state Wk filter appended, as the Evaluator simulates it.
  EXPECT_EQ(k.loop().num_states(), 5 + 8);
  k.SimulateExact();
  EXPECT_TRUE(k.last_status().ok);
  EXPECT_EQ(k.last_status().engine, "exact");
  k.SimulateCvode();
  EXPECT_TRUE(k.last_status().ok);
  EXPECT_EQ(k.last_status().engine, "cvode");
  k.SimulateCvodeSaturated();
  EXPECT_TRUE(k.last_status().ok);
  EXPECT_GT(k.last_status().saturation_switches, 0);  // 5 kN is reached at t = 0+
  const std::vector<std::string> names = {"simulate_exact_road_step", "simulate_cvode_road_step",
                                          "evaluate_candidate", "lqr", "place", "comfort_lyapunov"};
  const auto kernels = k.Kernels();
  for (size_t i = 0; i < names.size(); ++i) EXPECT_EQ(kernels[i].name, names[i]);
}

TEST(MicroKernels, SelectiveRoadStepIsTheFullStateDeflection) {
  // simulate_exact_road_step samples y only; it must be the y of the full simulation, whose
  // peak-relative 2 % settling is REFERENCE.md's 4.2887 s for the paper K.
  const Problem p = Paper();
  MicroKernels k(p);
  sim::Simulator s;
  sim::Trajectory full;
  const Scenario* sc = p.FindScenario("road_step");
  ASSERT_NE(sc, nullptr);
  const auto L = sim::BuildLoop(p.plant, p.controller, p.FindDesign("paper")->K, sc->channel);
  sim::SimulationOptions o = sc->simulation;
  o.engine = sim::Engine::kExact;
  ASSERT_TRUE(s.Simulate(L, sc->input, o, &full).ok);
  // The kernels keep their trajectory private: compare through the checksum of the last sample.
  const double before = k.checksum();
  k.SimulateExact();
  const int y = p.roles.suspension_deflection;
  // Rounding differs (stacked output rows against stacked states): 1e-12 m of a 0.2 m response.
  EXPECT_NEAR(k.checksum() - before, full.Y(y, full.num_samples() - 1), 1e-12);
  const auto m = metrics::ComputeOutputMetrics(full.t, full.Y.row(y).transpose(), 0.0, 0.25, sc->step_metrics);
  ASSERT_TRUE(m.settling_peak_relative.time().has_value());
  EXPECT_NEAR(*m.settling_peak_relative.time(), 4.2887, 5e-5);
}

TEST(MicroKernels, RunMicroBenchmarksReturnsMediansForTheAskedKernels) {
  const Problem p = Paper();
  MicroOptions o;
  o.repetitions = 3;
  o.min_repetition_s = 0;
  const auto r = RunMicroBenchmarks(p, o, {"lqr", "place"});
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].name, "lqr");
  EXPECT_EQ(r[1].name, "place");
  for (const auto& m : r) {
    EXPECT_EQ(m.repetitions, 3);
    EXPECT_GE(m.iterations, 1);
    EXPECT_LE(m.min_s, m.median_s);
    EXPECT_LE(m.median_s, m.max_s);
  }
}

TEST(MicroOptions, ValidateNamesTheField) {
  MicroOptions o;
  o.repetitions = 0;
  try {
    o.Validate();
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("MicroOptions::repetitions = 0 must be >= 1"), std::string::npos);
  }
  o = MicroOptions{};
  o.saturated_max_force_N = -1;
  EXPECT_THROW(o.Validate(), std::invalid_argument);
}

TEST(MicroKernels, UnknownScenarioIsAnError) {
  const Problem p = Paper();
  MicroOptions o;
  o.scenario = "nope";
  EXPECT_THROW(MicroKernels(p, o), std::invalid_argument);
}

}  // namespace
}  // namespace gaintune::bench
