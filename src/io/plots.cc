#include "gaintune/io/plots.h"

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
    if (std::isfinite(c.y(k))) return true;
  return false;
}

}  // namespace

bool PlottingAvailable() {
  return std::system("gnuplot -e \"set terminal pngcairo\" >/dev/null 2>&1") == 0;
}

std::string PlotPanels(const std::string& png_path, const std::string& title, const std::string& xlabel,
                       const std::vector<Panel>& panels, int columns, int width_px, int height_px) {
  namespace fs = std::filesystem;
  const fs::path target(png_path);
  const std::string stem = ".tmp.plot." + std::to_string(::getpid()) + "." + target.filename().string();
  const fs::path dir = target.parent_path().empty() ? fs::path(".") : target.parent_path();
  const fs::path data = dir / (stem + ".dat"), script = dir / (stem + ".gp"), tmp_png = dir / (stem + ".png");
  auto cleanup = [&]() {
    std::error_code ec;
    fs::remove(data, ec);
    fs::remove(script, ec);
    fs::remove(tmp_png, ec);
  };
  {
    // One gnuplot data block per curve with a finite point, separated by two blank lines
    // (index i; gnuplot does not count an empty block).
    std::ofstream out(data);
    if (!out) return "cannot write " + data.string();
    for (const auto& p : panels)
      for (const auto& c : p.curves) {
        if (!HasPoints(c)) continue;
        for (Eigen::Index k = 0; k < c.x.size(); ++k)
          if (std::isfinite(c.y(k))) out << c.x(k) << " " << c.y(k) << "\n";
        out << "\n\n";
      }
  }
  const int rows = static_cast<int>((panels.size() + columns - 1) / columns);
  std::ostringstream gp;
  gp << "set terminal pngcairo size " << width_px << "," << height_px << " font 'sans,10' noenhanced\n"
     << "set output " << Quote(tmp_png.string()) << "\n"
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
        gp << Quote(data.string()) << " index " << index++ << " with lines lw 1.5 title " << Quote(p.curves[i].label);
      } else {
        gp << "NaN with lines lw 1.5 title " << Quote(p.curves[i].label + " (no finite points)");
      }
    }
    if (p.curves.empty()) gp << "NaN notitle";
    gp << "\n";
    if (!any) gp << "unset label 1\nset autoscale x\nset autoscale y\n";
  }
  gp << "unset multiplot\n";
  {
    std::ofstream out(script);
    if (!out) {
      cleanup();
      return "cannot write " + script.string();
    }
    out << gp.str();
  }
  const std::string cmd = "gnuplot " + ShellQuote(script.string()) + " 2>&1";
  FILE* pipe = popen(cmd.c_str(), "r");
  if (!pipe) {
    cleanup();
    return "cannot start gnuplot";
  }
  std::string messages;
  char buf[256];
  while (fgets(buf, sizeof buf, pipe)) messages += buf;
  const int rc = pclose(pipe);
  if (rc != 0 || !fs::exists(tmp_png)) {
    cleanup();
    return "gnuplot failed (is package gnuplot-nox installed?): " + messages.substr(0, 300);
  }
  std::error_code ec;
  fs::rename(tmp_png, target, ec);
  cleanup();
  if (ec) return "cannot rename onto " + png_path + ": " + ec.message();
  return "";
}

}  // namespace gaintune::io
