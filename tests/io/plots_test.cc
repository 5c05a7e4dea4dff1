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

TEST(Plots, PlotSamplesKeepEveryPixelColumnsExtremes) {
  // 30 001 samples of a rough signal onto 500 columns: each column's first, lowest, highest and
  // last sample, in order, and nothing else; NaN samples are dropped.
  const int n = 30001, buckets = 500;
  Eigen::VectorXd x = Eigen::VectorXd::LinSpaced(n, 0, 30), y(n);
  for (int k = 0; k < n; ++k) y(k) = std::sin(0.37 * k) + 0.001 * k;
  y(12345) = NAN;
  const auto keep = PlotSamples(x, y, buckets);
  ASSERT_LE(keep.size(), 4u * buckets);
  ASSERT_GE(keep.size(), 2u * buckets);
  for (size_t i = 1; i < keep.size(); ++i) ASSERT_LT(keep[i - 1], keep[i]);
  for (auto k : keep) ASSERT_NE(k, 12345);
  // Column by column: the kept samples of a column hold its minimum and maximum.
  const double width = 30.0 / buckets;
  std::vector<double> lo(buckets, INFINITY), hi(buckets, -INFINITY), klo(buckets, INFINITY), khi(buckets, -INFINITY);
  for (int k = 0; k < n; ++k) {
    if (!std::isfinite(y(k))) continue;
    const int b = std::min(buckets - 1, static_cast<int>(x(k) / width));
    lo[b] = std::min(lo[b], y(k));
    hi[b] = std::max(hi[b], y(k));
  }
  for (auto k : keep) {
    const int b = std::min(buckets - 1, static_cast<int>(x(k) / width));
    klo[b] = std::min(klo[b], y(k));
    khi[b] = std::max(khi[b], y(k));
  }
  for (int b = 0; b < buckets; ++b) {
    EXPECT_EQ(klo[b], lo[b]) << "column " << b;
    EXPECT_EQ(khi[b], hi[b]) << "column " << b;
  }
  EXPECT_EQ(keep.front(), 0);
  EXPECT_EQ(keep.back(), n - 1);
  // A short curve is kept whole.
  const auto all = PlotSamples(x.head(100), y.head(100), buckets);
  EXPECT_EQ(all.size(), 100u);
}

TEST(Plots, ABatchDrawsEveryPlotAndNamesTheOneThatFails) {
  if (!PlottingAvailable()) GTEST_SKIP() << "gnuplot with pngcairo is not installed";
  namespace fs = std::filesystem;
  const fs::path dir = fs::temp_directory_path() / ("gaintune_plots_batch_" + std::to_string(::getpid()));
  fs::create_directories(dir);
  Curve c{"sine", Eigen::VectorXd::LinSpaced(2000, 0, 10), Eigen::VectorXd::LinSpaced(2000, 0, 10).array().sin()};
  Panel linear{"y", {c}, false}, logy{"y", {c}, true};
  PlotBatch batch;
  const std::string a = (dir / "a.png").string(), b = (dir / "b.png").string(),
                    missing = (dir / "no_such_folder" / "c.png").string(), d = (dir / "d.png").string();
  batch.Add(a, "first", "t", {linear, logy});
  batch.Add(b, "second", "t", {linear}, 1, 600, 400);
  batch.Add(missing, "third", "t", {linear});  // its data cannot be written
  batch.Add(d, "fourth", "t", {logy, linear});
  const auto errors = batch.Run();
  ASSERT_EQ(errors.size(), 4u);
  EXPECT_EQ(errors[0], "");
  EXPECT_EQ(errors[1], "");
  EXPECT_NE(errors[2].find("cannot write"), std::string::npos) << errors[2];
  EXPECT_EQ(errors[3], "");
  EXPECT_TRUE(IsPng(a));
  EXPECT_TRUE(IsPng(b));
  EXPECT_TRUE(IsPng(d));
  // Nothing of the batch is left beside the plots (data, script, temporary PNGs).
  int files = 0;
  for (const auto& e : fs::directory_iterator(dir)) files += e.is_regular_file();
  EXPECT_EQ(files, 3);
  fs::remove_all(dir);
}

}  // namespace
}  // namespace gaintune::io
