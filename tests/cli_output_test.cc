// The command line's output folders (issue 18, items 6 to 8): a second run into the same --out is
// refused, a bad --out is refused before any tuning, an interrupted run leaves no temporary files.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "test_util.h"

namespace gaintune {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

// The tracking problem with a tuner that would run for 600 s.
fs::path LongProblem(const std::string& name) {
  nlohmann::json j = testing::TrackingProblem();
  j["simulation"]["cross_check"] = false;
  j["designs"].push_back({{"name", "tuned"}, {"method", "tune"}, {"algorithm", "GN_ISRES"}, {"start", "start"},
                          {"max_evaluations", 10000000}, {"max_wall_time_s", 600}, {"bound_factor", 20}});
  const fs::path dir = fs::path(::testing::TempDir()) / ("gaintune_cli_out_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "p.json") << j.dump(2);
  return dir;
}

std::vector<std::string> Leftovers(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string f = e.path().filename().string();
    if (f.find(".staging-") != std::string::npos || f.rfind(".tmp", 0) == 0) out.push_back(f);
  }
  return out;
}

TEST(CliOutput, ABadOutFolderIsRefusedBeforeTuning) {
  const fs::path dir = LongProblem("bad");
  std::ofstream(dir / "afile") << "x";
  const auto t0 = std::chrono::steady_clock::now();
  const auto r = testing::RunCommand("timeout 60 " + std::string(GAINTUNE_CLI) + " tune " + (dir / "p.json").string() +
                                     " --quiet --out " + (dir / "afile").string());
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_THAT(r.text, HasSubstr("exists and is not a folder"));
  EXPECT_THAT(r.text, ::testing::Not(HasSubstr("internal error")));
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(30));  // no 600 s tuning first
  fs::create_symlink(dir / "nowhere", dir / "dangling");
  const auto r2 = testing::RunCommand(std::string(GAINTUNE_CLI) + " tune " + (dir / "p.json").string() +
                                      " --quiet --out " + (dir / "dangling").string());
  EXPECT_EQ(r2.code, 2) << r2.text;
  EXPECT_THAT(r2.text, HasSubstr("symbolic link"));
}

TEST(CliOutput, ASecondRunIntoTheSameFolderIsRefusedAndAnInterruptedOneLeavesNothing) {
  const fs::path dir = LongProblem("lock");
  const std::string out = (dir / "out").string();
  // The first run holds the folder for 4 s, then SIGINT ends it: nothing written.
  std::thread first([&] {
    const auto r = testing::RunCommand("timeout --preserve-status -s INT 4 " + std::string(GAINTUNE_CLI) + " tune " +
                                       (dir / "p.json").string() + " --quiet --out " + out);
    EXPECT_EQ(r.code, 130) << r.text;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  const auto second = testing::RunCommand(std::string(GAINTUNE_CLI) + " simulate " + (dir / "p.json").string() +
                                          " --quiet --out " + out);
  first.join();
  EXPECT_EQ(second.code, 2) << second.text;
  EXPECT_THAT(second.text, HasSubstr("in use by another gaintune run"));
  EXPECT_FALSE(fs::exists(out));
  EXPECT_TRUE(Leftovers(dir).empty());
  // Now free: a run goes through.
  const auto third = testing::RunCommand(std::string(GAINTUNE_CLI) + " simulate " + (dir / "p.json").string() +
                                         " --quiet --out " + out);
  EXPECT_EQ(third.code, 0) << third.text;
  EXPECT_TRUE(fs::exists(dir / "out" / "simulation.json"));
}

}  // namespace
}  // namespace gaintune
