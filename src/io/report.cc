#include "gaintune/io/report.h"

#include <algorithm>
#include <filesystem>
#include <iomanip>
#include <sstream>

#include "core/parallel.h"

namespace gaintune::io {
namespace {

std::string Cell(const std::optional<double>& v, int precision = 4) {
  if (!v) return "-";
  std::ostringstream os;
  os << std::setprecision(precision) << *v;
  return os.str();
}

std::string SettlingCell(const metrics::Settling& s) {
  if (s.status == metrics::SettlingStatus::kNotSettled) return "not settled";
  if (s.status == metrics::SettlingStatus::kUndefined) return "-";
  return Cell(s.time_s);
}

}  // namespace

std::string SummaryTable(const Problem& pr, const std::vector<DesignResult>& designs) {
  std::ostringstream os;
  const int iy = pr.roles.suspension_deflection >= 0 ? pr.roles.suspension_deflection : 0;
  const std::string yname = pr.plant.output_names[iy];
  for (const auto& d : designs) {
    os << "design " << d.name << " (" << d.method << ")  K = [";
    for (Eigen::Index i = 0; i < d.K.rows(); ++i) {
      if (i) os << "; ";
      for (Eigen::Index j = 0; j < d.K.cols(); ++j) os << (j ? " " : "") << std::setprecision(6) << d.K(i, j);
    }
    os << "]\n  spectral abscissa " << std::setprecision(5) << d.poles.spectral_abscissa << " 1/s"
       << (d.poles.stable ? "" : "  UNSTABLE") << "\n";
    if (!d.error.empty()) os << "  error: " << d.error << "\n";
    // Columns at least one wider than their longest entry ("discrete", a long scenario name).
    std::size_t wn = 14, we = 8;
    for (const auto& s : d.scenarios) {
      wn = std::max(wn, s.name.size() + 1);
      we = std::max(we, s.status.engine.size() + 1);
    }
    const int name_w = static_cast<int>(wn), engine_w = static_cast<int>(we);
    os << "  " << std::left << std::setw(name_w) << "scenario" << std::setw(engine_w) << "engine" << std::setw(11)
       << ("peak " + yname.substr(0, 4)) << std::setw(13) << "settle 2% s" << std::setw(11) << "overshoot%"
       << std::setw(10) << "rebound%" << std::setw(11) << "peak u N" << std::setw(10) << "a_w m/s2"
       << std::setw(10) << "tyre/stat" << "\n";
    for (const auto& s : d.scenarios) {
      os << "  " << std::setw(name_w) << s.name << std::setw(engine_w) << s.status.engine;
      if (!s.status.ok) {
        os << "FAILED: " << s.status.message << " at t = " << s.status.failed_at_s << " s\n";
        continue;
      }
      const auto& m = s.outputs[iy];
      os << std::setw(11) << Cell(m.peak) << std::setw(13) << SettlingCell(m.settling_peak_relative)
         << std::setw(11) << Cell(m.overshoot_percent) << std::setw(10) << Cell(m.rebound_percent)
         << std::setw(11) << Cell(s.peak_control_N.size() ? std::optional<double>(s.peak_control_N.maxCoeff()) : std::nullopt)
         << std::setw(10) << Cell(s.comfort ? std::optional<double>(s.comfort->aw_rms) : std::nullopt)
         << std::setw(10) << Cell(s.max_tyre_load_ratio, 3);
      if (s.seat_comfort) os << " seat a_w " << Cell(s.seat_comfort->aw_rms);
      if (s.cross_check_max_rel_diff)
        os << " [" << s.cross_check_engine << " agrees to " << std::setprecision(2) << *s.cross_check_max_rel_diff << "]";
      os << "\n";
    }
    for (const auto& st : d.stationary)
    {
      os << "  stationary " << st.scenario << " (ISO 8608 class " << st.road_class << ", Lyapunov): a_w = "
         << Cell(st.weighted_rms) << " m/s^2";
      if (pr.plant.seat) os << ", at the seat " << Cell(st.seat_weighted_rms) << " m/s^2";
      os << "\n";
    }
    os << std::right;
  }
  return os.str();
}

std::string PutPlot(OutputSink& sink, const std::string& rel, const std::string& title, const std::string& xlabel,
                    const std::vector<Panel>& panels, int columns, int width_px, int height_px) {
  const std::string local = sink.ScratchPath(rel);
  const std::string err = PlotPanels(local, title, xlabel, panels, columns, width_px, height_px);
  if (!err.empty()) return err;
  sink.PutFile(rel, local);
  return "";
}

OutputFiles WriteRunOutputs(const Problem& pr, const std::vector<DesignResult>& designs, const RunInfo& info,
                            OutputSink& sink, const std::string& json_name, const std::function<bool()>& cancelled) {
  OutputFiles files;
  auto check = [&]() {
    if (cancelled && cancelled()) throw WriteCancelled();
  };
  check();
  sink.Put(json_name, ResultJson(pr, designs, info));
  files.written.push_back(json_name);
  for (const auto& d : designs)
    for (const auto& s : d.scenarios) {
      if (s.trajectory.num_samples() == 0) continue;
      check();
      const std::string rel = "csv/" + d.name + "__" + s.name + ".csv";
      sink.Put(rel, TrajectoryCsv(pr, s));
      files.written.push_back(rel);
    }
  // Plots: y, xs, u, body acceleration per scenario, every design overlaid.
  auto row_of = [&](const std::string& name) { return pr.plant.OutputIndex(name); };
  struct Want { std::string label; int row; bool control; };  // control: row is the actuator
  std::vector<Want> want;
  if (pr.roles.rear_suspension_deflection >= 0) {
    // A half car: both axles' deflections and the pitch.
    want.push_back({"front suspension deflection y_f [m]", pr.roles.suspension_deflection, false});
    want.push_back({"rear suspension deflection y_r [m]", pr.roles.rear_suspension_deflection, false});
    if (row_of("pitch_angle") >= 0) want.push_back({"pitch angle [rad]", row_of("pitch_angle"), false});
  } else {
    if (pr.roles.suspension_deflection >= 0) want.push_back({"suspension deflection y [m]", pr.roles.suspension_deflection, false});
    if (row_of("body_displacement") >= 0) want.push_back({"body displacement xs [m]", row_of("body_displacement"), false});
  }
  if (pr.plant.num_inputs() == 1) want.push_back({"actuator force u [N]", 0, true});
  else
    for (int i = 0; i < pr.plant.num_inputs(); ++i) want.push_back({pr.plant.input_names[i] + " [N]", i, true});
  if (pr.roles.body_acceleration >= 0) want.push_back({"body acceleration [m/s^2]", pr.roles.body_acceleration, false});
  if (want.size() < 4)
    for (int i = 0; i < pr.plant.num_outputs() && want.size() < 4; ++i)
      if (i != pr.roles.suspension_deflection && i != pr.roles.body_acceleration)
        want.push_back({pr.plant.output_names[i], i, false});
  if (!PlottingAvailable()) {
    files.warnings.push_back("gnuplot with pngcairo not found (apt-get install -y gnuplot-nox): no plots written");
    return files;
  }
  // The reference for "passive against each design": the first design with K = 0, else the first.
  int reference = designs.empty() ? -1 : 0;
  for (size_t i = 0; i < designs.size(); ++i)
    if (designs[i].K.size() && designs[i].K.cwiseAbs().maxCoeff() == 0) {
      reference = static_cast<int>(i);
      break;
    }
  // The plots are drawn at once on the machine's cores, a batch of them per core (one gnuplot
  // process each: its start costs about as much as a plot); the sink hands out their scratch
  // paths and takes the files in one thread, in the order below.
  struct PlotJob {
    size_t si;
    std::vector<int> which;
    std::string rel, local, error;
    bool drawn = false;
  };
  std::vector<PlotJob> jobs;
  auto plot = [&](PlotJob& job, PlotBatch& batch) {
    const size_t si = job.si;
    const std::vector<int>& which = job.which;
    std::vector<Panel> panels;
    for (const auto& w : want) {
      Panel p;
      p.ylabel = w.label;
      for (int di : which) {
        const auto& d = designs[di];
        if (si >= d.scenarios.size() || d.scenarios[si].trajectory.num_samples() == 0) continue;
        const auto& tr = d.scenarios[si].trajectory;
        Curve c;
        c.label = d.name;
        c.x = tr.t;
        if (w.control && w.row >= tr.U.rows()) continue;
        c.y = w.control ? Eigen::VectorXd(tr.U.row(w.row).transpose()) : Eigen::VectorXd(tr.Y.row(w.row).transpose());
        p.curves.push_back(std::move(c));
      }
      if (!p.curves.empty()) panels.push_back(std::move(p));
    }
    if (panels.empty()) return;
    const auto& sc = pr.scenarios[si];
    std::string names;
    for (int di : which) names += (names.empty() ? "" : ", ") + designs[di].name;
    batch.Add(job.local, pr.name + ": " + sc.name + " (" + std::string(ToString(sc.input_type)) + " on " +
                             sc.channel_name + "): " + names, "time [s]", panels);
    job.drawn = true;
  };
  std::vector<int> all(designs.size());
  for (size_t i = 0; i < designs.size(); ++i) all[i] = static_cast<int>(i);
  for (size_t si = 0; si < pr.scenarios.size(); ++si) {
    jobs.push_back({si, all, "plots/" + pr.scenarios[si].name + ".png", "", ""});
    for (size_t di = 0; di < designs.size(); ++di) {
      if (static_cast<int>(di) == reference || reference < 0) continue;
      jobs.push_back({si, {reference, static_cast<int>(di)}, "plots/" + designs[di].name + "/" + pr.scenarios[si].name + ".png", "", ""});
    }
  }
  for (auto& job : jobs) job.local = sink.ScratchPath(job.rel);
  const size_t batches = std::min<size_t>(HardwareThreads(), jobs.size());
  ParallelFor(batches, HardwareThreads(), [&](size_t b) {
    PlotBatch batch;
    std::vector<PlotJob*> mine;
    for (size_t i = b; i < jobs.size(); i += batches) {
      if (cancelled && cancelled()) return;
      plot(jobs[i], batch);
      if (jobs[i].drawn) mine.push_back(&jobs[i]);
    }
    const std::vector<std::string> errors = batch.Run();
    for (size_t k = 0; k < mine.size(); ++k) mine[k]->error = errors[k];
  });
  check();
  for (auto& job : jobs) {
    if (!job.drawn) continue;  // no curve to draw
    if (!job.error.empty()) {
      files.warnings.push_back(job.error);
      continue;
    }
    sink.PutFile(job.rel, job.local);
    files.written.push_back(job.rel);
  }
  return files;
}

}  // namespace gaintune::io
