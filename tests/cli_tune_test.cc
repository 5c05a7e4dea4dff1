// `gaintune tune` end to end: result contract, requirements, tuning history, and interruption.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "test_util.h"

namespace gaintune {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

using Out = testing::CommandOutput;
Out Sh(const std::string& cmd) { return testing::RunCommand(cmd); }

// The double-integrator tracking problem of tests/tune/tuner_test.cc with a tuner.
fs::path WriteProblem(const std::string& name, const std::string& algorithm, long evaluations) {
  nlohmann::json j = testing::TrackingProblem();
  j["simulation"]["cross_check"] = false;
  j["designs"].push_back({{"name", "tuned"}, {"method", "tune"}, {"algorithm", algorithm}, {"start", "start"},
                          {"max_evaluations", evaluations}, {"max_wall_time_s", 600}, {"bound_factor", 20}});
  const fs::path dir = fs::path(::testing::TempDir()) / ("gaintune_tune_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "p.json") << j.dump(2);
  return dir;
}

TEST(CliTune, WritesResultWithRequirementsAndHistory) {
  const fs::path dir = WriteProblem("ok", "LN_COBYLA", 300);
  const Out r = Sh(std::string(GAINTUNE_CLI) + " tune " + (dir / "p.json").string() + " --out " + (dir / "out").string());
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_THAT(r.text, HasSubstr("requirements tuned"));
  const auto j = testing::ReadJsonFile((dir / "out" / "result.json").string());
  const auto& d = j["designs"][1];
  EXPECT_EQ(d["name"], "tuned");
  EXPECT_EQ(d["method"], "tune");
  EXPECT_TRUE(d["requirements"]["feasible"].get<bool>());
  EXPECT_TRUE(d["requirements"]["constraints"][0]["holds"].get<bool>());
  EXPECT_EQ(d["tuning"]["algorithm"], "LN_COBYLA");
  EXPECT_GT(d["tuning"]["evaluations"].get<long>(), 10);
  EXPECT_FALSE(d["tuning"]["history"].empty());
  EXPECT_NEAR(d["K"][0][0].get<double>(), 1.0, 1e-3);  // the binding force limit (tuner_test.cc)
  // The start design is not feasible-optimal: its objective is worse.
  EXPECT_GT(j["designs"][0]["requirements"]["objective"].get<double>(), d["requirements"]["objective"].get<double>());
}

TEST(CliTune, InterruptedRunWritesNothingAndSaysWhereItStopped) {
  const fs::path dir = WriteProblem("int", "GN_ISRES", 10000000);
  const Out r = Sh("timeout --preserve-status -s INT 2 " + std::string(GAINTUNE_CLI) + " tune " +
                   (dir / "p.json").string() + " --quiet --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 130) << r.text;
  EXPECT_THAT(r.text, HasSubstr("interrupted: design tuned stopped after"));
  EXPECT_THAT(r.text, HasSubstr("nothing written"));
  EXPECT_FALSE(fs::exists(dir / "out"));
}

TEST(CliTune, CheckpointKeepsTheBestDesignSoFar) {
  const fs::path dir = WriteProblem("ckpt", "GN_ISRES", 10000000);
  const Out r = Sh("timeout --preserve-status -s TERM 2 " + std::string(GAINTUNE_CLI) + " tune " +
                   (dir / "p.json").string() + " --quiet --checkpoint --out " + (dir / "out").string());
  EXPECT_EQ(r.code, 130) << r.text;
  const auto j = testing::ReadJsonFile((dir / "out" / "result.json").string());
  EXPECT_THAT(j["provenance"]["command"].get<std::string>(), HasSubstr("interrupted"));
  EXPECT_TRUE(j["designs"][1]["tuning"]["interrupted"].get<bool>());
}

}  // namespace
}  // namespace gaintune
