// PlotPanels (gnuplot): a curve without a finite point (a tuner that never found a feasible
// point, whose convergence curve is all NaN) and a panel with no plottable curve still give a
// PNG, not "gnuplot failed" (gnuplot refuses an empty data block).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <unistd.h>
#include <filesystem>
#include <fstream>

#include "gaintune/io/plots.h"

namespace gaintune::io {
namespace {

bool IsPng(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char sig[8] = {};
  in.read(sig, 8);
  return in && sig[0] == '\x89' && sig[1] == 'P' && sig[2] == 'N' && sig[3] == 'G';
}

TEST(Plots, CurvesWithoutFinitePointsStillGiveAPng) {
  if (!PlottingAvailable()) GTEST_SKIP() << "gnuplot with pngcairo is not installed";
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("gaintune_plots_test_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  Curve empty{"never feasible", Eigen::VectorXd::LinSpaced(5, 1, 5), Eigen::VectorXd::Constant(5, NAN)};
  Curve some{"feasible from 3", Eigen::VectorXd::LinSpaced(5, 1, 5), Eigen::VectorXd::Constant(5, NAN)};
  some.y(3) = 2;
  some.y(4) = 1;
  Panel mixed{"best objective", {empty, some}, true};
  Panel none{"best objective", {empty}, true};
  const std::string a = (dir / "mixed.png").string(), b = (dir / "none.png").string();
  EXPECT_EQ(PlotPanels(a, "mixed", "evaluations", {mixed}, 1), "");
  EXPECT_TRUE(IsPng(a));
  EXPECT_EQ(PlotPanels(b, "none", "evaluations", {none, mixed}, 2), "");
  EXPECT_TRUE(IsPng(b));
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gaintune::io
