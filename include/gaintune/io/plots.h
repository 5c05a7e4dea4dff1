// Plots through gnuplot (Debian package gnuplot-nox, pngcairo terminal): panels of curves
// against a shared x axis, written atomically as PNG.
#pragma once

#include <string>
#include <vector>

#include <Eigen/Dense>

namespace gaintune::io {

struct Curve {
  std::string label;
  Eigen::VectorXd x, y;
};

struct Panel {
  std::string ylabel;
  std::vector<Curve> curves;
  bool log_y = false;
};

// The samples of a curve a plot draws: its finite points reduced to the first, the smallest
// and the largest, and the last of each of `buckets` equal x intervals (a pixel column each),
// in order. A line through them covers the same pixels as one through all samples, peaks
// included; a curve with at most 4 x buckets finite points keeps them all. x ascending.
std::vector<Eigen::Index> PlotSamples(const Eigen::VectorXd& x, const Eigen::VectorXd& y, int buckets);

// True when a gnuplot binary that can write PNG is on the PATH.
bool PlottingAvailable();

// Plots drawn by one gnuplot process (its start costs about as much as a plot). Add() writes a
// plot's data beside its target at once; Run() draws them all and moves each PNG into place,
// returning per plot "" or the reason it failed (after a failed batch each plot is drawn again
// alone, so the reason is its own). Not thread-safe; one batch per thread is.
class PlotBatch {
 public:
  PlotBatch();
  ~PlotBatch();
  PlotBatch(const PlotBatch&) = delete;
  PlotBatch& operator=(const PlotBatch&) = delete;
  void Add(const std::string& png_path, const std::string& title, const std::string& xlabel,
           const std::vector<Panel>& panels, int columns = 2, int width_px = 1000, int height_px = 750);
  std::vector<std::string> Run();

 private:
  struct Item;
  std::string Draw(size_t first, size_t last);
  std::vector<Item> items_;
};

// Writes a PNG of the panels stacked in a grid (columns x rows). Returns "" on success or the
// reason it failed (gnuplot missing, gnuplot error); never throws for a plotting failure.
std::string PlotPanels(const std::string& png_path, const std::string& title, const std::string& xlabel,
                       const std::vector<Panel>& panels, int columns = 2, int width_px = 1000,
                       int height_px = 750);

}  // namespace gaintune::io
