#include "gaintune/io/plots.h"

#include <algorithm>
#include <atomic>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace gaintune::io {
namespace {

std::string Quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "''";
    else out += c;
  }
  return out + "'";
}

std::string ShellQuote(const std::string& s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "'\\''";
    else out += c;
  }
  return out + "'";
}

bool HasPoints(const Curve& c) {
  for (Eigen::Index k = 0; k < c.y.size(); ++k)
    if (std::isfinite(c.x(k)) && std::isfinite(c.y(k))) return true;
  return false;
}

// Shortest decimal that reads back as v (gnuplot parses it as a double).
void PutNumber(std::string& out, double v) {
  char buf[32];
  const auto r = std::to_chars(buf, buf + sizeof buf, v);
  out.append(buf, r.ptr);
}

}  // namespace

std::vector<Eigen::Index> PlotSamples(const Eigen::VectorXd& x, const Eigen::VectorXd& y, int buckets) {
  std::vector<Eigen::Index> keep;
  const Eigen::Index n = std::min(x.size(), y.size());
  Eigen::Index finite = 0;
  for (Eigen::Index k = 0; k < n; ++k) finite += std::isfinite(x(k)) && std::isfinite(y(k));
  if (buckets < 1 || finite <= 4 * static_cast<Eigen::Index>(buckets)) {
    for (Eigen::Index k = 0; k < n; ++k)
      if (std::isfinite(x(k)) && std::isfinite(y(k))) keep.push_back(k);
    return keep;
  }
  double x0 = INFINITY, x1 = -INFINITY;
  for (Eigen::Index k = 0; k < n; ++k)
    if (std::isfinite(x(k)) && std::isfinite(y(k))) { x0 = std::min(x0, x(k)); x1 = std::max(x1, x(k)); }
  const double width = x1 > x0 ? (x1 - x0) / buckets : 1.0;
  // One bucket at a time: its first, lowest, highest and last sample, each once, in order.
  int current = -1;
  Eigen::Index first = -1, lo = -1, hi = -1, last = -1;
  auto flush = [&]() {
    if (first < 0) return;
    Eigen::Index c[4] = {first, lo, hi, last};
    std::sort(c, c + 4);
    for (int i = 0; i < 4; ++i)
      if (i == 0 || c[i] != c[i - 1]) keep.push_back(c[i]);
  };
  for (Eigen::Index k = 0; k < n; ++k) {
    if (!std::isfinite(x(k)) || !std::isfinite(y(k))) continue;
    const int b = std::min(buckets - 1, static_cast<int>((x(k) - x0) / width));
    if (b != current) {
      flush();
      current = b;
      first = lo = hi = k;
    }
    if (y(k) < y(lo)) lo = k;
    if (y(k) > y(hi)) hi = k;
    last = k;
  }
  flush();
  return keep;
}

bool PlottingAvailable() {
  return std::system("gnuplot -e \"set terminal pngcairo\" >/dev/null 2>&1") == 0;
}

struct PlotBatch::Item {
  std::string png, tmp_png, data, script_text, title, xlabel;
  int columns, width_px, height_px;
  std::string error;
};

PlotBatch::PlotBatch() = default;
PlotBatch::~PlotBatch() {
  std::error_code ec;
  for (const auto& it : items_) {
    std::filesystem::remove(it.data, ec);
    std::filesystem::remove(it.tmp_png, ec);
  }
}

void PlotBatch::Add(const std::string& png_path, const std::string& title, const std::string& xlabel,
                    const std::vector<Panel>& panels, int columns, int width_px, int height_px) {
  namespace fs = std::filesystem;
  static std::atomic<unsigned long> counter{0};
  Item it;
  it.png = png_path;
  it.title = title;
  it.xlabel = xlabel;
  it.columns = columns;
  it.width_px = width_px;
  it.height_px = height_px;
  const fs::path target(png_path);
  const std::string stem = ".tmp.plot." + std::to_string(::getpid()) + "." + std::to_string(counter++) + "." +
                           target.filename().string();
  const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  it.data = (dir / (stem + ".dat")).string();
  it.tmp_png = (dir / (stem + ".png")).string();
  {
    // One gnuplot data block per curve with a finite point, separated by two blank lines
    // (index i; gnuplot does not count an empty block).
    // A panel is width / columns pixels wide: a curve keeps the samples of one bucket per pixel
    // column (PlotSamples), so that a 30 s road sampled every millisecond costs gnuplot a few
    // thousand points, not 30 000.
    const int buckets = std::max(1, width_px / std::max(columns, 1));
    std::string text;
    for (const auto& p : panels)
      for (const auto& c : p.curves) {
        if (!HasPoints(c)) continue;
        for (Eigen::Index k : PlotSamples(c.x, c.y, buckets)) {
          PutNumber(text, c.x(k));
          text += ' ';
          PutNumber(text, c.y(k));
          text += '\n';
        }
        text += "\n\n";
      }
    std::ofstream out(it.data, std::ios::binary);
    out << text;
    if (!out) it.error = "cannot write " + it.data;
  }
  const int rows = static_cast<int>((panels.size() + columns - 1) / columns);
  std::ostringstream gp;
  // Each plot of a batch starts from gnuplot's defaults (reset keeps the terminal and output).
  gp << "reset\n"
     << "set terminal pngcairo size " << width_px << "," << height_px << " font 'sans,10' noenhanced\n"
     << "set output " << Quote(it.tmp_png) << "\n"
     << "set multiplot layout " << rows << "," << columns << " title " << Quote(title) << "\n"
     << "set grid\nset key top right\nset xlabel " << Quote(xlabel) << "\n";
  int index = 0;
  for (const auto& p : panels) {
    gp << "set ylabel " << Quote(p.ylabel) << "\n" << (p.log_y ? "set logscale y\n" : "unset logscale y\n");
    // A curve without a finite point (a tuner that never found a feasible one) keeps its key
    // entry; a panel with none gets fixed ranges and a note (gnuplot refuses an empty plot).
    bool any = false;
    for (const auto& c : p.curves) any = any || HasPoints(c);
    if (!any) gp << "set xrange [0:1]\nset yrange [1:10]\nset label 1 'no finite points' at graph 0.5,0.5 center\n";
    gp << "plot ";
    for (size_t i = 0; i < p.curves.size(); ++i) {
      if (i) gp << ", ";
      if (HasPoints(p.curves[i])) {
        gp << Quote(it.data) << " index " << index++ << " with lines lw 1.5 title " << Quote(p.curves[i].label);
      } else {
        gp << "NaN with lines lw 1.5 title " << Quote(p.curves[i].label + " (no finite points)");
      }
    }
    if (p.curves.empty()) gp << "NaN notitle";
    gp << "\n";
    if (!any) gp << "unset label 1\nset autoscale x\nset autoscale y\n";
  }
  gp << "unset multiplot\nunset output\n";
  it.script_text = gp.str();
  items_.push_back(std::move(it));
}

// Runs gnuplot on the script of items [first, last); "" or what gnuplot said.
std::string PlotBatch::Draw(size_t first, size_t last) {
  namespace fs = std::filesystem;
  const fs::path script = fs::path(items_[first].data).replace_extension(".gp");
  {
    std::ofstream out(script);
    for (size_t i = first; i < last; ++i) out << items_[i].script_text;
    if (!out) {
      std::error_code ec;
      fs::remove(script, ec);
      return "cannot write " + script.string();
    }
  }
  const std::string cmd = "gnuplot " + ShellQuote(script.string()) + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) {
    std::error_code ec;
    fs::remove(script, ec);
    return "cannot start gnuplot";
  }
  std::string messages;
  char buf[256];
  while (fgets(buf, sizeof buf, pipe)) messages += buf;
  const int rc = pclose(pipe);
  std::error_code ec;
  fs::remove(script, ec);
  bool all = true;
  for (size_t i = first; i < last; ++i) all = all && fs::exists(items_[i].tmp_png);
  if (rc != 0 || !all) return "gnuplot failed (is package gnuplot-nox installed?): " + messages.substr(0, 300);
  return "";
}

std::vector<std::string> PlotBatch::Run() {
  namespace fs = std::filesystem;
  std::vector<std::string> errors(items_.size());
  if (items_.empty()) return errors;
  // One gnuplot process for the whole batch (its start costs about as much as a plot); when it
  // fails, each plot is drawn again alone, so that the error names the plot that has it.
  bool ok = true;
  for (const auto& it : items_) ok = ok && it.error.empty();
  if (ok) ok = Draw(0, items_.size()).empty();
  for (size_t i = 0; i < items_.size(); ++i) {
    Item& it = items_[i];
    if (!ok && it.error.empty()) it.error = Draw(i, i + 1);
    if (it.error.empty()) {
      std::error_code ec;
      fs::rename(it.tmp_png, it.png, ec);
      if (ec) it.error = "cannot rename onto " + it.png + ": " + ec.message();
    }
    errors[i] = it.error;
    std::error_code ec;
    fs::remove(it.data, ec);
    fs::remove(it.tmp_png, ec);
  }
  return errors;
}

std::string PlotPanels(const std::string& png_path, const std::string& title, const std::string& xlabel,
                       const std::vector<Panel>& panels, int columns, int width_px, int height_px) {
  PlotBatch batch;
  batch.Add(png_path, title, xlabel, panels, columns, width_px, height_px);
  return batch.Run().front();
}

}  // namespace gaintune::io
