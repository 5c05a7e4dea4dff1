#include "gaintune/io/problem_file.h"

#include "gaintune/core/vocabulary.h"
#include "gaintune/core/linalg.h"
#include "gaintune/core/variants.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

#include "gaintune/road/iso8608.h"
#include "gaintune/road/profiles.h"
#include "gaintune/sim/simulator.h"
#include "io/json_reader.h"

namespace gaintune::io {
namespace {

// Largest CSV road profile read (a 5e6-row profile of "time,height" lines is about 200 MB).
constexpr std::uintmax_t kMaxCsvBytes = kMaxCsvFileBytes;

std::string Fmt(double v) {
  std::ostringstream os;
  os << v;
  return os.str();
}

std::string Bytes(std::uintmax_t b) {
  std::string s = std::to_string(b) + " bytes";
  if (b >= (1ull << 20) && b % (1ull << 20) == 0) s += " (" + std::to_string(b >> 20) + " MiB)";
  return s;
}

// A CSV header cell: empty (only where allowed) or not number-looking: after blanks and an
// optional sign it starts with neither a digit nor '.', nor with inf or nan in any case. So
// "time_s", "\"height\"", "[m]" are names and "0.05x", "-1", "Inf" are not.
bool IsCsvNameCell(const std::string& raw, bool required) {
  auto b = raw.find_first_not_of(" \t\r");
  if (b == std::string::npos) return !required;
  if (raw[b] == '+' || raw[b] == '-') ++b;
  if (b == raw.size()) return true;  // a lone sign
  const unsigned char c0 = static_cast<unsigned char>(raw[b]);
  if (std::isdigit(c0) || c0 == '.') return false;
  std::string head = raw.substr(b, 3);
  for (auto& ch : head) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
  return head != "inf" && head != "nan";
}

// A header row: the time and value columns hold names, and no cell looks like a number.
bool IsCsvHeaderRow(const std::vector<std::string>& cells, long tc, long vc) {
  if (std::max(tc, vc) >= static_cast<long>(cells.size())) return false;
  for (size_t i = 0; i < cells.size(); ++i)
    if (!IsCsvNameCell(cells[i], static_cast<long>(i) == tc || static_cast<long>(i) == vc)) return false;
  return true;
}

const char* FileTypeName(std::filesystem::file_type t) {
  switch (t) {
    case std::filesystem::file_type::directory: return "a directory";
    case std::filesystem::file_type::character: return "a character device";
    case std::filesystem::file_type::block: return "a block device";
    case std::filesystem::file_type::fifo: return "a FIFO (named pipe)";
    case std::filesystem::file_type::socket: return "a socket";
    default: return "not a regular file";
  }
}

void RequireName(const JsonNode& n, const std::string& name) {
  if (name.empty() || name.size() > 64) n.FailValue("must be 1 to 64 characters");
  for (char c : name)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '_' || c == '-' || c == '.'))
      n.FailValue("may hold only letters, digits, '_', '-' and '.'");
}

plant::QuarterCarParams ReadQuarterCar(const JsonNode& params) {
  params.ExpectObject({"sprung_mass_kg", "unsprung_mass_kg", "suspension_stiffness_N_per_m",
                       "suspension_damping_Ns_per_m", "tyre_stiffness_N_per_m",
                       "tyre_damping_Ns_per_m", "gravity_m_per_s2"});
  plant::QuarterCarParams p;
  p.sprung_mass_kg = params.Positive("sprung_mass_kg");
  p.unsprung_mass_kg = params.Positive("unsprung_mass_kg");
  p.suspension_stiffness_N_per_m = params.Positive("suspension_stiffness_N_per_m");
  p.suspension_damping_Ns_per_m = params.NonNegative("suspension_damping_Ns_per_m");
  p.tyre_stiffness_N_per_m = params.Positive("tyre_stiffness_N_per_m");
  p.tyre_damping_Ns_per_m = params.NonNegative("tyre_damping_Ns_per_m", 0.0);
  p.gravity_m_per_s2 = params.Positive("gravity_m_per_s2", 9.80665);
  return p;
}

plant::AxleParams ReadAxle(const JsonNode& axle) {
  if (!axle.is_object()) axle.Fail("must be an object, got " + TypeName(axle.json()));
  axle.ExpectObject({"unsprung_mass_kg", "suspension_stiffness_N_per_m", "suspension_damping_Ns_per_m",
                     "tyre_stiffness_N_per_m", "tyre_damping_Ns_per_m", "description", "source"});
  axle.String("description", std::string());
  axle.String("source", std::string());
  plant::AxleParams p;
  p.unsprung_mass_kg = axle.Positive("unsprung_mass_kg");
  p.suspension_stiffness_N_per_m = axle.Positive("suspension_stiffness_N_per_m");
  p.suspension_damping_Ns_per_m = axle.NonNegative("suspension_damping_Ns_per_m");
  p.tyre_stiffness_N_per_m = axle.Positive("tyre_stiffness_N_per_m");
  p.tyre_damping_Ns_per_m = axle.NonNegative("tyre_damping_Ns_per_m", 0.0);
  return p;
}

// /plant/params of a half_car (plant::HalfCarParams).
plant::HalfCarParams ReadHalfCar(const JsonNode& params) {
  if (!params.is_object()) params.Fail("must be an object, got " + TypeName(params.json()));
  params.ExpectObject({"body_mass_kg", "pitch_inertia_kg_m2", "front_axle_to_cg_m", "rear_axle_to_cg_m", "front",
                       "rear", "travel_speed_kmh", "gravity_m_per_s2", "seat_position_m"});
  plant::HalfCarParams p;
  p.body_mass_kg = params.Positive("body_mass_kg");
  p.pitch_inertia_kg_m2 = params.Positive("pitch_inertia_kg_m2");
  p.front_axle_to_cg_m = params.Positive("front_axle_to_cg_m");
  p.rear_axle_to_cg_m = params.Positive("rear_axle_to_cg_m");
  p.front = ReadAxle(params.At("front"));
  p.rear = ReadAxle(params.At("rear"));
  if (params.Has("travel_speed_kmh")) p.travel_speed_m_per_s = params.Positive("travel_speed_kmh") / 3.6;
  p.gravity_m_per_s2 = params.Positive("gravity_m_per_s2", 9.80665);
  if (auto xs = params.Get("seat_position_m")) {
    p.seat_position_m = xs->Number();
    if (!(p.seat_position_m > -p.rear_axle_to_cg_m && p.seat_position_m < p.front_axle_to_cg_m))
      xs->FailValue("must lie between the axles (-rear_axle_to_cg_m < x < front_axle_to_cg_m)");
  }
  return p;
}

// A bump stop: {compression_m, extension_m (at least one), stiffness_N_per_m, description}.
struct BumpStop {
  double compression_m = INFINITY, extension_m = INFINITY, stiffness_N_per_m = 0;
};
BumpStop ReadBumpStop(const JsonNode& bs) {
  if (!bs.is_object()) bs.Fail("must be an object, got " + TypeName(bs.json()));
  bs.ExpectObject({"compression_m", "extension_m", "stiffness_N_per_m", "description"});
  bs.String("description", std::string());
  if (!bs.Has("compression_m") && !bs.Has("extension_m"))
    bs.Fail("needs \"compression_m\" or \"extension_m\" (the free travel to the stop)");
  BumpStop stop;
  stop.compression_m = bs.Has("compression_m") ? bs.Positive("compression_m") : INFINITY;
  stop.extension_m = bs.Has("extension_m") ? bs.Positive("extension_m") : INFINITY;
  stop.stiffness_N_per_m = bs.Positive("stiffness_N_per_m");
  return stop;
}

// /controller/actuator {"type": "hydraulic", ...}: every actuator an electro-hydraulic one
// (sim::HydraulicActuator).
void ReadHydraulicActuator(const JsonNode& ac, const plant::StateSpace& P, sim::ControllerStructure* c) {
  ac.ExpectObject({"type", "piston_area_m2", "supply_pressure_Pa", "alpha_Pa_per_m3", "beta_per_s", "gamma",
                   "spool_time_constant_s", "force_gain_m_per_N", "velocity_gain_s", "velocity_outputs",
                   "description", "source"});
  ac.String("description", std::string());
  ac.String("source", std::string());
  sim::HydraulicActuator h;
  h.piston_area_m2 = ac.Positive("piston_area_m2");
  h.supply_pressure_Pa = ac.Positive("supply_pressure_Pa");
  h.alpha_Pa_per_m3 = ac.Positive("alpha_Pa_per_m3");
  h.beta_per_s = ac.NonNegative("beta_per_s");
  h.gamma = ac.Positive("gamma");
  h.spool_time_constant_s = ac.Positive("spool_time_constant_s");
  h.force_gain_m_per_N = ac.Positive("force_gain_m_per_N");
  h.velocity_gain_s = ac.Has("velocity_gain_s") ? ac.NonNegative("velocity_gain_s") : h.FeedForwardGain();
  if (!std::isfinite(h.velocity_gain_s)) ac.At("velocity_gain_s").FailValue("must be finite");
  // The relative velocity (body minus wheel) each actuator's piston moves with: named, or the
  // quarter car's and the half car's suspension velocities.
  const int m = P.num_inputs();
  std::vector<int> v;
  if (auto vo = ac.Get("velocity_outputs")) {
    const auto names = vo->StringList();
    if (static_cast<int>(names.size()) != m)
      vo->Fail("has " + std::to_string(names.size()) + " entries, must have one per actuator (" + std::to_string(m) + ")");
    for (size_t i = 0; i < names.size(); ++i) {
      const int idx = P.OutputIndex(names[i]);
      JsonNode at = vo->is_string() ? *vo : vo->Index(i);
      if (idx < 0) at.FailValue("is not an output of the plant");
      if (P.D.row(idx).cwiseAbs().maxCoeff() != 0 || P.F1.row(idx).cwiseAbs().maxCoeff() != 0)
        at.FailValue("depends on the actuator force or the road's velocity: not a piston velocity");
      v.push_back(idx);
    }
  } else if (m == 1 && P.OutputIndex("suspension_velocity") >= 0) {
    v = {P.OutputIndex("suspension_velocity")};
  } else if (m == 2 && P.OutputIndex("front_suspension_velocity") >= 0 && P.OutputIndex("rear_suspension_velocity") >= 0) {
    v = {P.OutputIndex("front_suspension_velocity"), P.OutputIndex("rear_suspension_velocity")};
  } else {
    ac.Fail("needs \"velocity_outputs\": the plant output of each actuator's piston velocity (body minus wheel)");
  }
  c->hydraulic = h;
  c->velocity_outputs = v;
}

// /controller/actuator: a first-order lag (time_constant_s, or bandwidth_Hz: tau = 1 / (2 pi f))
// and a force rate limit, each a number (every actuator) or one entry per actuator; or a
// hydraulic actuator.
void ReadActuator(const JsonNode& ac, const plant::StateSpace& P, sim::ControllerStructure* c) {
  if (!ac.is_object()) ac.Fail("must be an object, got " + TypeName(ac.json()));
  if (P.is_discrete()) ac.Fail("actuator dynamics need a continuous-time plant");
  if (ac.Has("type")) {
    const std::string type = ac.At("type").String();
    if (type == "hydraulic") return ReadHydraulicActuator(ac, P, c);
    if (type != "lag") ac.At("type").FailValue("must be \"lag\" (a first-order lag, the default) or \"hydraulic\"");
  }
  ac.ExpectObject({"type", "time_constant_s", "bandwidth_Hz", "max_rate_N_per_s", "description", "source"});
  ac.String("description", std::string());
  ac.String("source", std::string());
  const int m = P.num_inputs();
  auto per_actuator = [&](const char* key) {
    const JsonNode n = ac.At(key);
    Eigen::VectorXd v = n.is_number() ? Eigen::VectorXd::Constant(m, n.Number()) : n.Vector();
    if (v.size() != m)
      n.Fail("has " + std::to_string(v.size()) + " entries, must have one per actuator (" + std::to_string(m) + ")");
    if ((v.array() <= 0).any()) n.FailValue("must be > 0");
    return v;
  };
  if (ac.Has("time_constant_s") && ac.Has("bandwidth_Hz"))
    ac.At("bandwidth_Hz").Fail("give time_constant_s or bandwidth_Hz, not both");
  if (ac.Has("time_constant_s")) c->actuator_time_constant_s = per_actuator("time_constant_s");
  if (ac.Has("bandwidth_Hz"))
    c->actuator_time_constant_s = (2 * M_PI * per_actuator("bandwidth_Hz").array()).inverse().matrix();
  if (ac.Has("max_rate_N_per_s")) {
    if (c->actuator_time_constant_s.size() == 0)
      ac.At("max_rate_N_per_s").Fail("a force rate limit needs the actuator's lag (time_constant_s or bandwidth_Hz)");
    c->max_force_rate_N_per_s = per_actuator("max_rate_N_per_s");
  }
  if (c->actuator_time_constant_s.size() == 0) ac.Fail("needs time_constant_s or bandwidth_Hz");
}

// /plant/seat: a suspended seat with a one-mass driver on the quarter car's body (plant/seat.h).
plant::SeatParams ReadSeat(const JsonNode& n) {
  if (!n.is_object()) n.Fail("must be an object, got " + TypeName(n.json()));
  n.ExpectObject({"mass_kg", "stiffness_N_per_m", "damping_Ns_per_m", "driver", "description", "source"});
  n.String("description", std::string());
  n.String("source", std::string());
  plant::SeatParams s;
  s.seat_mass_kg = n.Positive("mass_kg");
  s.seat_stiffness_N_per_m = n.Positive("stiffness_N_per_m");
  s.seat_damping_Ns_per_m = n.NonNegative("damping_Ns_per_m");
  JsonNode d = n.At("driver");
  if (!d.is_object()) d.Fail("must be an object, got " + TypeName(d.json()));
  d.ExpectObject({"mass_kg", "natural_frequency_Hz", "damping_ratio", "description", "source"});
  d.String("description", std::string());
  d.String("source", std::string());
  s.driver_mass_kg = d.Positive("mass_kg");
  s.driver_natural_frequency_Hz = d.Positive("natural_frequency_Hz", 5.0);
  s.driver_damping_ratio = d.NonNegative("damping_ratio", 0.475);
  return s;
}

void ReadStateSpace(const JsonNode& pl, const LoaderLimits& limits, Problem* pr) {
  pl.ExpectObject({"type", "description", "A", "B", "E", "E1", "C", "D", "F", "F1", "state_names", "state_units",
                   "input_names", "disturbance_names", "output_names", "output_units",
                   "sample_time_s", "roles", "seat"});
  pl.String("description", std::string());
  if (pl.Has("seat"))
    pl.At("seat").Fail("a seat needs a quarter_car plant: its force acts on the body, which a state_space plant does not name");
  plant::StateSpace s;
  s.A = pl.At("A").Matrix();
  const auto n = s.A.rows();
  if (n == 0 || s.A.cols() != n)
    pl.At("A").Fail("must be a non-empty square matrix, got " + std::to_string(s.A.rows()) + " x " +
                    std::to_string(s.A.cols()));
  if (n > limits.max_states)
    pl.At("A").Fail("has " + std::to_string(n) + " states, more than the limit " +
                    std::to_string(limits.max_states));
  s.B = pl.At("B").Matrix();
  if (s.B.rows() == 1 && n > 1 && s.B.cols() == n) s.B.transposeInPlace();  // a flat column
  auto shape = [&](const char* key, const Eigen::MatrixXd& M, Eigen::Index r, Eigen::Index c) {
    if (M.rows() != r || (c >= 0 && M.cols() != c))
      pl.At(key).Fail("is " + std::to_string(M.rows()) + " x " + std::to_string(M.cols()) +
                      ", must be " + std::to_string(r) + " x " + (c >= 0 ? std::to_string(c) : "k"));
  };
  shape("B", s.B, n, -1);
  if (s.B.cols() == 0) pl.At("B").Fail("must have at least one column (actuator)");
  if (auto e = pl.Get("E")) {
    s.E = e->Matrix();
    if (s.E.rows() == 1 && n > 1 && s.E.cols() == n) s.E.transposeInPlace();
    shape("E", s.E, n, -1);
  }
  if (auto c = pl.Get("C")) {
    s.C = c->Matrix();
    if (s.C.cols() != n) shape("C", s.C, s.C.rows(), n);
  } else {
    s.C = Eigen::MatrixXd::Identity(n, n);
  }
  const auto q = s.C.rows(), m = s.B.cols(), p = s.E.size() ? s.E.cols() : 0;
  if (auto d = pl.Get("D")) { s.D = d->Matrix(); shape("D", s.D, q, m); }
  if (auto f = pl.Get("F")) { s.F = f->Matrix(); shape("F", s.F, q, p); }
  // Derivative of the disturbance (a road step through a damper): x' = ... + E1 w', y = ... + F1 w'.
  if (auto e1 = pl.Get("E1")) {
    s.E1 = e1->Matrix();
    if (s.E1.rows() == 1 && n > 1 && s.E1.cols() == n) s.E1.transposeInPlace();
    shape("E1", s.E1, n, p);
  }
  if (auto f1 = pl.Get("F1")) { s.F1 = f1->Matrix(); shape("F1", s.F1, q, p); }
  auto names = [&](const char* key, std::vector<std::string>* out, Eigen::Index count, bool identifiers) {
    auto node = pl.Get(key);
    if (!node) return;
    *out = node->StringList();
    if (static_cast<Eigen::Index>(out->size()) != count)
      node->Fail("has " + std::to_string(out->size()) + " names, must have " + std::to_string(count));
    std::set<std::string> seen;
    for (size_t i = 0; i < out->size(); ++i) {
      if (!identifiers) continue;
      // A single name may be written as a string instead of a list of one.
      const JsonNode at = node->is_string() ? *node : node->Index(i);
      RequireName(at, (*out)[i]);
      if (!seen.insert((*out)[i]).second) at.FailValue("appears twice");
    }
  };
  names("state_names", &s.state_names, n, true);
  names("state_units", &s.state_units, n, false);
  names("input_names", &s.input_names, m, true);
  names("disturbance_names", &s.disturbance_names, p, true);
  names("output_names", &s.output_names, q, true);
  names("output_units", &s.output_units, q, false);
  if (auto ts = pl.Get("sample_time_s")) {
    s.sample_time_s = ts->Number();
    if (!(*s.sample_time_s > 0)) ts->FailValue("must be > 0");
  }
  try {
    s.Complete();
  } catch (const std::invalid_argument& e) {
    pl.Fail(e.what());
  }
  pr->plant = s;
  if (auto roles = pl.Get("roles")) {
    roles->ExpectObject({"body_acceleration", "suspension_deflection", "dynamic_tyre_force",
                         "static_tyre_load_N"});
    auto role = [&](const char* key, int* out) {
      if (!roles->Has(key)) return;
      const std::string name = roles->At(key).String();
      *out = s.OutputIndex(name);
      if (*out < 0) roles->At(key).FailValue("is not one of the plant's output names");
    };
    role("body_acceleration", &pr->roles.body_acceleration);
    role("suspension_deflection", &pr->roles.suspension_deflection);
    role("dynamic_tyre_force", &pr->roles.dynamic_tyre_force);
    pr->roles.static_tyre_load_N = roles->NonNegative("static_tyre_load_N", 0.0);
  }
}

void CheckStabilisable(const JsonNode& where, const Problem& pr) {
  // PBH on the plant augmented with its integrators: u must reach every unstable mode.
  const auto& s = pr.plant;
  const int ni = pr.controller.num_integrators();
  Eigen::MatrixXd A0, B0;
  sim::AugmentedPlant(s, pr.controller, &A0, &B0);
  // One rule for the loader and LQR (linalg::CheckStabilisability): only a clearly uncontrollable
  // unstable mode refuses; a numerically inconclusive one does not.
  const auto modes = linalg::UnstabilisableModes(A0, B0, s.is_discrete());
  std::ostringstream bad;
  int count = 0;
  for (const auto& z : modes) {
    bad << (count++ ? ", " : "") << z.real() << (z.imag() >= 0 ? "+" : "") << z.imag() << "i";
  }
  if (count)
    where.Fail("the plant with its integrators is not stabilisable: mode(s) " + bad.str() +
               " cannot be moved by the actuators (PBH test)" +
               (ni ? "; an integrated output that u cannot steer makes a pole at 0 that no gain moves" : ""));
}

road::Signal ReadInput(const JsonNode& in, const std::string& base_dir, const sim::SimulationOptions& sim,
                       const LoaderLimits& limits, Scenario* sc) {
  const std::optional<InputType> parsed = TryParse<InputType>(in.At("type").String());
  if (!parsed) in.At("type").FailValue("must be one of " + ValidNames<InputType>());
  const InputType type = *parsed;
  sc->input_type = type;
  auto start = [&]() { return in.NonNegative("start_s", 0.0); };
  auto events = [&]() {
    JsonNode ev = in.At("events");
    if (ev.Size() == 0) ev.Fail("must hold at least one event");
    std::vector<road::InputEvent> out;
    for (size_t i = 0; i < ev.Size(); ++i) {
      JsonNode e = ev.Index(i);
      e.ExpectObject({"start_s", "duration_s", "amplitude"});
      out.push_back({e.NonNegative("start_s"), e.Positive("duration_s"), e.Number("amplitude", std::nullopt)});
    }
    return out;
  };
  try {
    if (type == InputType::kStep) {
      in.ExpectObject({"type", "amplitude", "start_s"});
      return road::StepInput(in.Number("amplitude", std::nullopt), start());
    }
    if (type == InputType::kRampStep) {
      in.ExpectObject({"type", "amplitude", "start_s", "rise_time_s"});
      return road::RampStepInput(in.Number("amplitude", std::nullopt), start(), in.Positive("rise_time_s"));
    }
    if (type == InputType::kBump) {
      in.ExpectObject({"type", "amplitude", "start_s", "duration_s"});
      return road::HalfSineBumpInput(in.Number("amplitude", std::nullopt), start(), in.Positive("duration_s"));
    }
    if (type == InputType::kPulses) {
      in.ExpectObject({"type", "events"});
      return road::PulseTrainInput(events());
    }
    if (type == InputType::kBumps) {
      in.ExpectObject({"type", "events"});
      return road::BumpTrainInput(events());
    }
    if (type == InputType::kSine) {
      in.ExpectObject({"type", "amplitude", "frequency_Hz", "phase_rad", "start_s", "duration_s"});
      return road::SineInput(in.Number("amplitude", std::nullopt), in.Positive("frequency_Hz"),
                             in.Number("phase_rad", 0.0), start(), in.NonNegative("duration_s", 0.0));
    }
    if (type == InputType::kIso8608) {
      in.ExpectObject({"type", "class", "speed_kmh", "speed_m_per_s", "length_m", "seed",
                       "n_min_cycles_per_m", "n_max_cycles_per_m"});
      road::RoadProfileOptions o;
      try {
        o.road_class = road::RoadClassFromString(in.At("class").String());
      } catch (const std::invalid_argument&) {
        in.At("class").FailValue("must be one of A, B, C, D, E, F, G, H");
      }
      if (in.Has("speed_kmh") == in.Has("speed_m_per_s"))
        in.Fail("give exactly one of speed_kmh and speed_m_per_s");
      o.speed_m_per_s = in.Has("speed_kmh") ? in.Positive("speed_kmh") / 3.6 : in.Positive("speed_m_per_s");
      o.length_m = in.NonNegative("length_m", 0.0);
      if (auto seed = in.Get("seed")) {
        const long v = seed->Integer();
        if (v < 0) seed->FailValue("must be >= 0");
        o.seed = static_cast<std::uint64_t>(v);
      }
      o.n_min_cycles_per_m = in.Positive("n_min_cycles_per_m", o.n_min_cycles_per_m);
      o.n_max_cycles_per_m = in.Positive("n_max_cycles_per_m", o.n_max_cycles_per_m);
      const double dt = sim.output_step_s;
      // The profile is synthesised by an FFT over length_m: bound its size like the horizon.
      if (o.length_m / (o.speed_m_per_s * dt) > static_cast<double>(limits.max_samples))
        in.At("length_m").FailValue("length_m / (speed * output step) = " +
                                    Fmt(o.length_m / (o.speed_m_per_s * dt)) +
                                    " samples exceeds the limit " + std::to_string(limits.max_samples));
      const int samples = static_cast<int>(sim::OutputGridSize(sim.horizon_s, dt));
      Eigen::VectorXd z;
      try {
        z = road::GenerateRoadProfile(o, dt, samples);
      } catch (const std::invalid_argument& e) {
        in.Fail(e.what());
      }
      // The vehicle starts at rest on the road: heights are taken relative to r(0).
      std::vector<double> t(samples), v(samples);
      for (int k = 0; k < samples; ++k) {
        t[k] = std::min(k * dt, sim.horizon_s);
        v[k] = z(k) - z(0);
      }
      sc->random_road = RandomRoadInfo{road::ToString(o.road_class), o.speed_m_per_s};
      return road::PiecewiseLinearInput(t, v);
    }
    if (type == InputType::kCsv) {
      in.ExpectObject({"type", "file", "time_column", "value_column", "scale"});
      const std::string file = in.At("file").String();
      const std::filesystem::path path = std::filesystem::path(base_dir) / file;
      // Only regular files: a device (/dev/zero, /dev/stdin) or a FIFO would never end.
      std::error_code ec;
      if (!std::filesystem::is_regular_file(path, ec))
        in.At("file").FailValue("must be a readable regular file (looked for " + path.string() + ")");
      const auto bytes = std::filesystem::file_size(path, ec);
      if (ec) in.At("file").FailValue("cannot be read (" + path.string() + ": " + ec.message() + ")");
      if (bytes > kMaxCsvBytes)
        in.At("file").FailValue(path.string() + " is " + std::to_string(bytes) + " bytes, more than the limit of " +
                                Bytes(kMaxCsvBytes));
      std::ifstream f(path);
      if (!f) in.At("file").FailValue("cannot be read (looked for " + path.string() + ")");
      const long tc = in.Has("time_column") ? in.At("time_column").Integer() : 0;
      const long vc = in.Has("value_column") ? in.At("value_column").Integer() : 1;
      if (tc < 0 || tc > 100) in.At("time_column").FailValue("must be in [0, 100]");
      if (vc < 0 || vc > 100) in.At("value_column").FailValue("must be in [0, 100]");
      const double scale = in.Number("scale", 1.0);
      std::vector<double> t, v;
      std::string line;
      int lineno = 0;
      while (std::getline(f, line)) {
        ++lineno;
        if (lineno == 1 && line.rfind("\xEF\xBB\xBF", 0) == 0) line.erase(0, 3);  // a UTF-8 byte order mark
        if (line.empty() || line[0] == '#') continue;
        std::vector<std::string> cells;
        std::stringstream ls(line);
        std::string cell;
        while (std::getline(ls, cell, ',')) cells.push_back(cell);
        auto parse = [&](long col, double* out) {
          if (col >= static_cast<long>(cells.size())) return false;
          try {
            size_t used = 0;
            *out = std::stod(cells[col], &used);
            // The whole cell must be the number ("1.5s" or "0.1;0.2" is not), and no hex.
            if (cells[col].find_first_of("xX") != std::string::npos) return false;
            if (cells[col].find_first_not_of(" \t\r", used) != std::string::npos) return false;
            return std::isfinite(*out) && std::abs(*out) <= limits.max_abs_value;
          } catch (...) {
            return false;
          }
        };
        double tv, vv;
        const bool ok_t = parse(tc, &tv), ok_v = parse(vc, &vv);
        if (!ok_t || !ok_v) {
          // Header lines before the first row of numbers: names only, so that a first row of
          // numbers with a typo ("0,0.05x") is refused like the same row further down.
          const bool header = t.empty() && IsCsvHeaderRow(cells, tc, vc);
          if (header) continue;
          in.At("file").FailValue(path.string() + " line " + std::to_string(lineno) +
                                  ": expected finite numbers in columns " + std::to_string(tc) +
                                  " and " + std::to_string(vc) +
                                  (t.empty() ? " (a line before the first row of numbers must be a header of "
                                               "names: no cell looking like a number)"
                                             : ""));
        }
        if (!t.empty() && !(tv > t.back()))
          in.At("file").FailValue(path.string() + " line " + std::to_string(lineno) + ": time " +
                                  Fmt(tv) + " s must be greater than the previous " + Fmt(t.back()) +
                                  " s (times must increase)");
        if (t.size() > static_cast<size_t>(limits.max_samples))
          in.At("file").FailValue("has more than " + std::to_string(limits.max_samples) + " rows");
        t.push_back(tv);
        v.push_back(vv * scale);
      }
      if (t.size() < 2) in.At("file").FailValue("must hold at least two (time, value) rows");
      if (t.front() < 0) in.At("file").FailValue("times must be >= 0");
      return road::PiecewiseLinearInput(t, v);
    }
  } catch (const ProblemError&) {
    throw;
  } catch (const std::invalid_argument& e) {
    in.Fail(e.what());
  }
  throw std::logic_error("ReadInput: input type without a reader");  // every InputType is read above
}

// sample_time: /plant/sample_time_s of a discrete plant, which is then the output step.
// "rise_time_limits": [low, high], fractions of the step (MATLAB stepinfo's RiseTimeLimits).
void ReadRiseTimeLimits(const JsonNode& s, metrics::StepMetricsOptions& o) {
  const auto n = s.Get("rise_time_limits");
  if (!n) return;
  if (!n->is_array() || n->Size() != 2) n->Fail("must be a list of two numbers [low, high]");
  const double lo = n->Index(0).Number(), hi = n->Index(1).Number();
  if (!(lo >= 0 && lo < hi && hi <= 1)) n->FailValue("must satisfy 0 <= low < high <= 1");
  o.rise_low = lo;
  o.rise_high = hi;
}

// "y_final" / "y_init": one number for every output, or {"output name": number, ...}. Empty when
// absent; otherwise one entry per output (nullopt: the default for that output).
std::vector<std::optional<double>> ReadPerOutput(const JsonNode& s, const char* key,
                                                 const std::vector<std::string>& outputs) {
  const auto n = s.Get(key);
  if (!n) return {};
  std::vector<std::optional<double>> v(outputs.size());
  if (n->is_number()) {
    const double x = n->Number();
    for (auto& e : v) e = x;
    return v;
  }
  if (!n->is_object()) n->Fail("must be a number or an object {output name: number}");
  for (auto it = n->json().begin(); it != n->json().end(); ++it) {
    const auto pos = std::find(outputs.begin(), outputs.end(), it.key());
    const JsonNode e = n->At(it.key().c_str());
    if (pos == outputs.end()) {
      std::string list;
      for (const auto& o : outputs) list += (list.empty() ? "" : ", ") + o;
      e.Fail("is not an output of the plant (" + list + ")");
    }
    v[static_cast<size_t>(pos - outputs.begin())] = e.Number();
  }
  return v;
}

sim::SimulationOptions ReadSimulation(const JsonNode& node, const sim::SimulationOptions& base,
                                      const LoaderLimits& limits,
                                      const std::optional<JsonNode>& sample_time) {
  sim::SimulationOptions o = base;
  o.horizon_s = node.Positive("horizon_s", base.horizon_s);
  o.output_step_s = node.Positive("output_step_s", base.output_step_s);
  if (node.Has("engine")) {
    try {
      o.engine = sim::EngineFromString(node.At("engine").String());
    } catch (const std::invalid_argument&) {
      node.At("engine").FailValue("must be one of " + ValidNames<sim::Engine>());
    }
  }
  o.rtol = node.Positive("rtol", base.rtol);
  o.atol = node.Positive("atol", base.atol);
  if (auto ms = node.Get("max_steps")) {
    o.max_steps = ms->Integer();
    if (o.max_steps <= 0) ms->FailValue("must be > 0");
  }
  // A value not written here comes from the defaults (or the plant's sample time): the message
  // then names this object, or /plant/sample_time_s.
  auto where = [&](const char* key) { return node.Has(key) ? node.At(key) : node; };
  JsonNode step = where("output_step_s");
  if (sample_time) {
    o.output_step_s = sample_time->Number();
    step = *sample_time;
  }
  if (o.rtol > 1e-2) where("rtol").FailValue("must be <= 1e-2");
  if (o.horizon_s > limits.max_horizon_s)
    where("horizon_s").FailValue("must be <= " + Fmt(limits.max_horizon_s) + " s (limit)");
  if (o.output_step_s > o.horizon_s)
    step.FailValue("output step " + Fmt(o.output_step_s) + " s must be <= horizon_s = " +
                   Fmt(o.horizon_s) + " s");
  if (o.horizon_s / o.output_step_s > static_cast<double>(limits.max_samples))
    step.FailValue("horizon_s / output step = " + Fmt(o.horizon_s) + " / " + Fmt(o.output_step_s) +
                   " = " + Fmt(o.horizon_s / o.output_step_s) + " samples exceeds the limit " +
                   std::to_string(limits.max_samples));
  return o;
}

// A weight: a full matrix, a flat list (its diagonal) or a number (1 x 1 / scalar times I).
Eigen::MatrixXd ReadWeight(const JsonNode& n, Eigen::Index size) {
  Eigen::MatrixXd W;
  if (n.is_number()) {
    W = n.Number() * Eigen::MatrixXd::Identity(size, size);
  } else if (n.Size() > 0 && !n.Index(0).is_array()) {
    W = n.Vector().asDiagonal();
  } else {
    W = n.Matrix();
  }
  if (W.rows() != size || W.cols() != size)
    n.Fail("is " + std::to_string(W.rows()) + " x " + std::to_string(W.cols()) + ", must be " +
           std::to_string(size) + " x " + std::to_string(size) + " (or a diagonal list of " +
           std::to_string(size) + ")");
  if ((W - W.transpose()).cwiseAbs().maxCoeff() > 1e-12 * std::max(1.0, W.cwiseAbs().maxCoeff()))
    n.Fail("must be symmetric");
  return W;
}

LqrSpec ReadLqr(const JsonNode& d, const Problem& pr, int nz) {
  const auto& P = pr.plant;
  const int m = P.num_inputs();
  LqrSpec l;
  if (d.Has("bryson") == (d.Has("Q") || d.Has("R")))
    d.Fail("give either Q and R, or bryson (allowed maxima), not both");
  if (auto b = d.Get("bryson")) {
    b->ExpectObject({"max_coordinates", "max_inputs"});
    l.weights_source = "bryson";
    const auto names = pr.controller.CoordinateNames(P);
    l.bryson_max_coordinates = Eigen::VectorXd::Constant(nz, INFINITY);
    JsonNode mc = b->At("max_coordinates");
    if (!mc.is_object()) mc.Fail("must be an object {coordinate name: allowed maximum}");
    for (auto it = mc.json().begin(); it != mc.json().end(); ++it) {
      JsonNode v(it.value(), mc.path() + "/" + it.key());
      int idx = -1;
      for (size_t i = 0; i < names.size(); ++i)
        if (names[i] == it.key()) idx = static_cast<int>(i);
      if (idx < 0) {
        std::string list;
        for (const auto& nm : names) list += (list.empty() ? "" : ", ") + nm;
        v.Fail("unknown gain coordinate (coordinates: " + list + ")");
      }
      const double x = v.Number();
      if (!(x > 0)) v.FailValue("must be > 0");
      l.bryson_max_coordinates(idx) = x;
    }
    if (!(l.bryson_max_coordinates.array().isFinite()).any())
      mc.Fail("must bound at least one coordinate");
    JsonNode mi = b->At("max_inputs");
    l.bryson_max_inputs = mi.is_number() ? Eigen::VectorXd::Constant(m, mi.Number()) : mi.Vector();
    if (l.bryson_max_inputs.size() != m)
      mi.Fail("has " + std::to_string(l.bryson_max_inputs.size()) + " entries, must have " + std::to_string(m));
    if ((l.bryson_max_inputs.array() <= 0).any()) mi.FailValue("must be > 0");
  } else {
    l.Q = ReadWeight(d.At("Q"), nz);
    l.R = ReadWeight(d.At("R"), m);
  }
  if (auto nn = d.Get("N")) {
    l.N = nn->Matrix();
    if (l.N.rows() != nz || l.N.cols() != m)
      nn->Fail("is " + std::to_string(l.N.rows()) + " x " + std::to_string(l.N.cols()) + ", must be " +
               std::to_string(nz) + " x " + std::to_string(m));
  }
  if (auto ts = d.Get("sample_time_s")) {
    if (P.is_discrete()) ts->Fail("the plant is discrete already: its lqr design is at the plant's sample time");
    l.sample_time_s = ts->Number();
    if (!(*l.sample_time_s > 0)) ts->FailValue("must be > 0");
  }
  l.discretize_weights = d.Bool("discretize_weights", true);
  return l;
}

PlaceSpec ReadPlace(const JsonNode& n, int nz) {
  PlaceSpec p;
  if (n.Size() != static_cast<size_t>(nz))
    n.Fail("has " + std::to_string(n.Size()) + " poles, must have " + std::to_string(nz) +
           " (one per gain coordinate)");
  for (size_t i = 0; i < n.Size(); ++i) {
    JsonNode e = n.Index(i);
    if (e.is_number()) {
      p.poles.emplace_back(e.Number(), 0.0);
    } else {
      if (e.Size() != 2) e.Fail("must be a number or [re, im]");
      p.poles.emplace_back(e.Index(0).Number(), e.Index(1).Number());
    }
  }
  return p;
}

// A tuner's settings; `algorithm_key` names its optimiser's key ("algorithm" in a tune design,
// "tuner" in a pareto design, whose "algorithm" is the front's).
TuneSpec ReadTune(const JsonNode& d, int nz, int m, const char* algorithm_key = "algorithm") {
  TuneSpec t;
  t.algorithm = d.String(algorithm_key, t.algorithm);
  if (!TryParse<Algorithm>(t.algorithm)) d.At(algorithm_key).FailValue("must be one of " + ValidNames<Algorithm>());
  t.local_algorithm = d.String("local_algorithm", t.local_algorithm);
  {
    const auto local = TryParse<Algorithm>(t.local_algorithm);
    if (!local || !Traits(*local).local_subsidiary) {
      std::string list;
      for (Algorithm x : AllAlgorithms())
        if (Traits(x).local_subsidiary) list += (list.empty() ? "" : ", ") + std::string(ToString(x));
      d.At("local_algorithm").FailValue("must be one of " + list);
    }
  }
  t.start = d.String("start", t.start);
  if (t.start == "given") {
    JsonNode k = d.At("start_K");
    t.start_K = k.Matrix();
    if (t.start_K.rows() != m || t.start_K.cols() != nz)
      k.Fail("is " + std::to_string(t.start_K.rows()) + " x " + std::to_string(t.start_K.cols()) + ", must be " +
             std::to_string(m) + " x " + std::to_string(nz));
  } else if (d.Has("start_K")) {
    d.At("start_K").Fail("only with \"start\": \"given\"");
  }
  if (auto me = d.Get("max_evaluations")) {
    t.max_evaluations = me->Integer();
    if (t.max_evaluations <= 0 || t.max_evaluations > 10000000) me->FailValue("must be in [1, 1e7]");
  }
  t.max_wall_time_s = d.Positive("max_wall_time_s", t.max_wall_time_s);
  if (t.max_wall_time_s > 86400) d.At("max_wall_time_s").FailValue("must be <= 86400 s");
  t.xtol_rel = d.Positive("xtol_rel", t.xtol_rel);
  t.ftol_rel = d.Positive("ftol_rel", t.ftol_rel);
  if (auto sd = d.Get("seed")) {
    const long v = sd->Integer();
    if (v < 0) sd->FailValue("must be >= 0");
    t.seed = static_cast<std::uint64_t>(v);
  }
  if (auto st = d.Get("starts")) {
    const long v = st->Integer();
    if (v < 1 || v > 1000) st->FailValue("must be in [1, 1000]");
    t.starts = static_cast<int>(v);
  }
  t.bound_factor = d.Positive("bound_factor", t.bound_factor);
  if (!(t.bound_factor > 1)) d.At("bound_factor").FailValue("must be > 1");
  t.start_spread = d.NonNegative("start_spread", t.start_spread);
  if (d.Has("initial_step")) {
    t.initial_step = d.Positive("initial_step", 0.5);
    if (t.initial_step > 10) d.At("initial_step").FailValue("must be <= 10 (a factor e^10 on the gains)");
  }
  return t;
}

MetricRef ReadMetricRef(const JsonNode& n, const Problem& pr) {
  MetricRef r;
  const std::string name = n.At("metric").String();
  const auto parsed = TryParse<Metric>(name);
  if (!parsed) n.At("metric").FailValue("must be one of " + ValidNames<Metric>());
  r.metric = *parsed;
  const MetricTraits traits = Traits(r.metric);
  if (traits.scope == MetricScope::kDesign) {
    if (n.Has("scenario") || n.Has("output")) n.Fail(name + " is a property of the design: no scenario or output");
    return r;
  }
  r.scenario = n.At("scenario").String();
  const Scenario* sc = pr.FindScenario(r.scenario);
  if (!sc) n.At("scenario").FailValue("is not a scenario of this problem");
  if (traits.scope == MetricScope::kOutput) {
    r.output = n.At("output").String();
    if (pr.plant.OutputIndex(r.output) < 0) n.At("output").FailValue("is not an output of the plant");
  } else if (n.Has("output")) {
    n.At("output").Fail(name + " is a per-scenario metric: no output");
  }
  if (traits.needs_random_road && !sc->random_road)
    n.At("scenario").FailValue(name + " needs an iso8608 scenario");
  switch (traits.role) {
    case MetricRole::kNone: break;
    case MetricRole::kBodyAcceleration:
      if (pr.roles.body_acceleration < 0) n.At("metric").FailValue("needs a body_acceleration output (plant roles)");
      break;
    case MetricRole::kSuspensionDeflection:
      if (pr.roles.suspension_deflection < 0)
        n.At("metric").FailValue("needs a suspension_deflection output (plant roles)");
      break;
    case MetricRole::kDynamicTyreForce:
      if (pr.roles.dynamic_tyre_force < 0 || pr.roles.static_tyre_load_N <= 0)
        n.At("metric").FailValue("needs a dynamic_tyre_force output and a static tyre load (plant roles)");
      break;
    case MetricRole::kBumpStop:
      if (pr.plant.elements.empty() ||
          std::none_of(pr.plant.elements.begin(), pr.plant.elements.end(),
                       [](const plant::ClipElement& e) { return e.kind == plant::ElementKind::kBumpStop; }))
        n.At("metric").FailValue("needs a plant with a bump_stop (plant.bump_stop)");
      break;
    case MetricRole::kRateLimit:
      if (pr.controller.max_force_rate_N_per_s.size() == 0 ||
          !(pr.controller.max_force_rate_N_per_s.array().isFinite()).any())
        n.At("metric").FailValue("needs a force rate limit (controller.actuator.max_rate_N_per_s)");
      break;
    case MetricRole::kSeat:
      if (!pr.plant.seat) n.At("metric").FailValue("needs a plant with a seat (plant.seat)");
      break;
  }
  return r;
}

ParetoSpec ReadPareto(const JsonNode& d, const Problem& pr, int nz, int m) {
  ParetoSpec s;
  if (auto a = d.Get("algorithm")) {
    const auto alg = TryParse<ParetoAlgorithm>(a->String());
    if (!alg) a->FailValue("must be one of " + ValidNames<ParetoAlgorithm>());
    s.algorithm = *alg;
  }
  JsonNode obj = d.At("objectives");
  if (!obj.is_array() || obj.Size() < 2 || obj.Size() > 3) obj.Fail("must list 2 or 3 metrics to minimise");
  if (s.algorithm == ParetoAlgorithm::kEpsilonConstraint && obj.Size() != 2)
    obj.Fail("epsilon_constraint sweeps exactly 2 metrics (use nsga2 for 3)");
  for (size_t i = 0; i < obj.Size(); ++i) {
    JsonNode t = obj.Index(i);
    t.ExpectObject({"metric", "scenario", "output"});
    s.objectives.push_back(ReadMetricRef(t, pr));
    for (size_t j = 0; j < i; ++j)
      if (s.objectives[j].Label() == s.objectives[i].Label()) t.Fail("names the same metric as objectives/" + std::to_string(j));
  }
  s.tune = ReadTune(d, nz, m, "tuner");
  if (s.tune.algorithm == "ipopt") d.At("tuner").FailValue("must be an NLopt or GT_ algorithm (Ipopt's surrogates do not take the sweep's bound)");
  if (d.Has("tuner") && s.algorithm != ParetoAlgorithm::kEpsilonConstraint) d.At("tuner").Fail("only with \"algorithm\": \"epsilon_constraint\"");
  if (!d.Has("max_evaluations")) s.tune.max_evaluations = 300;  // per sweep point
  if (auto p = d.Get("population")) {
    const long v = p->Integer();
    if (v < 8 || v > 10000 || v % 4 != 0) p->FailValue("must be a multiple of 4 in [8, 10000] (NSGA-II)");
    s.population = static_cast<int>(v);
  }
  if (auto g = d.Get("generations")) {
    const long v = g->Integer();
    if (v < 1 || v > 100000) g->FailValue("must be in [1, 100000]");
    s.generations = static_cast<int>(v);
  }
  if (auto p = d.Get("points")) {
    const long v = p->Integer();
    if (v < 3 || v > 1000) p->FailValue("must be in [3, 1000]");
    s.points = static_cast<int>(v);
  }
  if (static_cast<double>(s.population) * s.generations > 1e7) d.Fail("population x generations must be <= 1e7 evaluations");
  if (auto r = d.Get("reference_point")) {
    const Eigen::VectorXd v = r->Vector();
    if (static_cast<size_t>(v.size()) != s.objectives.size()) r->Fail("must have one number per objective metric");
    s.reference_point.assign(v.data(), v.data() + v.size());
  }
  return s;
}

// Variants and uncertain parameters name quarter-car parameters; the parameters they produce
// must be a valid plant (QuarterCarParams::Validate: masses and stiffnesses > 0, ...).
constexpr size_t kMaxVariants = 64;
constexpr long kMaxSamples = 100000;

QuarterCarParam ReadParamName(const JsonNode& n) {
  const auto which = TryParse<QuarterCarParam>(n.String());
  if (!which) n.FailValue("must be one of " + ValidNames<QuarterCarParam>());
  return *which;
}

void RequireValidParams(const JsonNode& at, const plant::QuarterCarParams& p) {
  try {
    p.Validate();
  } catch (const std::invalid_argument& e) {
    at.Fail(std::string("gives an invalid plant: ") + e.what());
  }
}

std::vector<PlantVariant> ReadVariants(const JsonNode& vs, const Problem& pr) {
  if (!pr.quarter_car) vs.Fail("plant variants need a quarter_car plant (named parameters to override)");
  if (!vs.is_array()) vs.Fail("must be a list of variants");
  if (vs.Size() > kMaxVariants) vs.Fail("has more than " + std::to_string(kMaxVariants) + " variants");
  std::vector<PlantVariant> out;
  std::set<std::string> names;
  for (size_t i = 0; i < vs.Size(); ++i) {
    JsonNode v = vs.Index(i);
    v.ExpectObject({"name", "description", "source", "params"});
    PlantVariant pv;
    pv.name = v.At("name").String();
    RequireName(v.At("name"), pv.name);
    if (pv.name == "nominal") v.At("name").FailValue("is the implicit nominal plant's name");
    if (!names.insert(pv.name).second) v.At("name").FailValue("is used by another variant");
    pv.description = v.String("description", std::string());
    pv.source = v.String("source", std::string());
    JsonNode params = v.At("params");
    if (!params.is_object() || params.json().empty())
      params.Fail("must be an object {parameter name: value} with at least one parameter");
    for (const auto& item : params.json().items()) {
      const JsonNode key_node = params.At(item.key().c_str());
      const auto which = TryParse<QuarterCarParam>(item.key());
      if (!which) params.Fail("has an unknown parameter \"" + item.key() + "\" (valid: " + ValidNames<QuarterCarParam>() + ")");
      pv.params.emplace_back(*which, key_node.Number());
    }
    RequireValidParams(params, ApplyVariant(*pr.quarter_car, pv));
    out.push_back(std::move(pv));
  }
  return out;
}

Uncertainty ReadUncertainty(const JsonNode& u, const Problem& pr) {
  if (!pr.quarter_car) u.Fail("uncertain parameters need a quarter_car plant (named parameters to sample)");
  u.ExpectObject({"description", "parameters", "samples", "seed"});
  Uncertainty out;
  out.description = u.String("description", std::string());
  if (auto n = u.Get("samples")) {
    const long v = n->Integer();
    if (v < 1 || v > kMaxSamples) n->FailValue("must be an integer in [1, " + std::to_string(kMaxSamples) + "]");
    out.samples = static_cast<int>(v);
  }
  if (auto seed = u.Get("seed")) {
    const long v = seed->Integer();
    if (v < 0) seed->FailValue("must be >= 0");
    out.seed = static_cast<std::uint64_t>(v);
  }
  JsonNode ps = u.At("parameters");
  if (!ps.is_array() || ps.Size() == 0) ps.Fail("must be a non-empty list of uncertain parameters");
  for (size_t i = 0; i < ps.Size(); ++i) {
    JsonNode p = ps.Index(i);
    p.ExpectObject({"name", "distribution", "min", "max", "mean", "std", "source"});
    UncertainParameter up;
    up.param = ReadParamName(p.At("name"));
    for (const auto& prev : out.parameters)
      if (prev.param == up.param) p.At("name").FailValue("is uncertain twice");
    const auto dist = TryParse<Distribution>(p.String("distribution", std::string("uniform")));
    if (!dist) p.At("distribution").FailValue("must be one of " + ValidNames<Distribution>());
    up.distribution = *dist;
    up.source = p.String("source", std::string());
    if (up.distribution == Distribution::kUniform) {
      p.ExpectObject({"name", "distribution", "min", "max", "source"});
      up.min = p.Number("min", std::nullopt);
      up.max = p.Number("max", std::nullopt);
      if (!(up.max > up.min)) p.At("max").FailValue("must be > min");
    } else {
      up.mean = p.Number("mean", std::nullopt);
      up.std = p.Positive("std");
      // Every quarter-car parameter has a lower limit (QuarterCarParams::Validate), which an
      // untruncated normal crosses with some probability: the lower truncation is required.
      if (!p.Has("min")) p.Fail("a normal distribution needs \"min\" (its lower truncation): every plant parameter has a lower limit");
      up.min = p.Number("min", std::nullopt);
      up.max = p.Has("max") ? p.Number("max", std::nullopt) : INFINITY;
      if (!(up.max > up.min)) p.At("max").FailValue("must be > min");
      // The truncated mass must not vanish in double precision.
      const double lo = (up.min - up.mean) / up.std, hi = (up.max - up.mean) / up.std;
      if (lo > 37 || hi < -37) p.Fail("the truncation [min, max] lies more than 37 standard deviations from the mean");
    }
    plant::QuarterCarParams at = *pr.quarter_car;
    SetParam(at, up.param, up.min);
    RequireValidParams(p.At("min"), at);
    if (std::isfinite(up.max)) {
      SetParam(at, up.param, up.max);
      RequireValidParams(p.At("max"), at);
    }
    out.parameters.push_back(up);
  }
  return out;
}

Requirements ReadRequirements(const JsonNode& rq, const Problem& pr) {
  rq.ExpectObject({"description", "objective", "combine", "constraints", "fixed_penalty", "over_variants"});
  Requirements out;
  if (auto ov = rq.Get("over_variants")) {
    const auto agg = TryParse<VariantAggregate>(ov->String());
    if (!agg) ov->FailValue("must be one of " + ValidNames<VariantAggregate>());
    out.over_variants = *agg;
    if (out.over_variants != VariantAggregate::kNominal && pr.variants.empty())
      ov->FailValue("needs plant variants (/variants)");
  }
  JsonNode obj = rq.At("objective");
  if (obj.Size() == 0) obj.Fail("must hold at least one term");
  for (size_t i = 0; i < obj.Size(); ++i) {
    JsonNode t = obj.Index(i);
    t.ExpectObject({"metric", "scenario", "output", "weight"});
    ObjectiveTerm term;
    term.ref = ReadMetricRef(t, pr);
    term.weight = t.Positive("weight", 1.0);
    out.objective.push_back(term);
  }
  const std::string combine = rq.String("combine", std::string("sum"));
  if (combine != "sum" && combine != "max") rq.At("combine").FailValue("must be sum or max");
  out.minmax = combine == "max";
  if (rq.Has("fixed_penalty")) out.fixed_penalty = rq.Positive("fixed_penalty", 1.0);
  if (auto cs = rq.Get("constraints")) {
    for (size_t i = 0; i < cs->Size(); ++i) {
      JsonNode c = cs->Index(i);
      c.ExpectObject({"metric", "scenario", "output", "max", "min", "relative_to", "description"});
      ConstraintSpec spec;
      spec.ref = ReadMetricRef(c, pr);
      if (c.Has("max") == c.Has("min")) c.Fail("needs exactly one of \"max\" (value <= max) and \"min\" (value >= min)");
      spec.at_least = c.Has("min");
      const char* key = spec.at_least ? "min" : "max";
      spec.bound = c.Number(key, std::nullopt);
      spec.relative_to = c.String("relative_to", std::string());
      if (!spec.relative_to.empty()) {
        const DesignSpec* d = pr.FindDesign(spec.relative_to);
        if (!d || d->method != DesignMethod::kGiven) c.At("relative_to").FailValue("must name a \"given\" design of this problem");
        if (!(spec.bound > 0)) c.At(key).FailValue("must be > 0 (a fraction of the reference design's value)");
      }
      out.constraints.push_back(spec);
    }
  }
  return out;
}

}  // namespace

std::string ReadTextFileGuarded(const std::string& path, const std::string& what, std::uintmax_t max_bytes) {
  namespace fs = std::filesystem;
  const std::string name = what + " " + path;
  std::error_code ec;
  const fs::file_status st = fs::status(path, ec);  // follows symbolic links
  if (st.type() == fs::file_type::not_found || (ec && st.type() == fs::file_type::none))
    throw std::runtime_error("cannot read " + name + ": " +
                             (ec ? ec.message() : std::string("No such file or directory")));
  if (st.type() != fs::file_type::regular)
    throw std::runtime_error(name + ": is " + FileTypeName(st.type()) +
                             ", not a regular file (only regular files are read)");
  const std::uintmax_t size = fs::file_size(path, ec);
  if (ec) throw std::runtime_error("cannot read " + name + ": " + ec.message());
  auto too_large = [&](const std::string& value) {
    return std::runtime_error(name + ": is " + value + ", more than the limit of " + Bytes(max_bytes));
  };
  if (size > max_bytes) throw too_large(std::to_string(size) + " bytes");
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + name + ": " + std::strerror(errno));
  // Read at most max_bytes + 1 bytes: a file that grows while being read is still bounded.
  std::string text;
  text.reserve(static_cast<size_t>(size));
  char buf[1 << 16];
  while (in) {
    const std::uintmax_t left = max_bytes - text.size();  // text.size() <= max_bytes here
    in.read(buf, static_cast<std::streamsize>(left < sizeof buf ? left + 1 : sizeof buf));
    text.append(buf, static_cast<size_t>(in.gcount()));
    if (text.size() > max_bytes)
      throw std::runtime_error(name + ": grew past the limit of " + Bytes(max_bytes) + " while being read");
    if (in.gcount() == 0) break;
  }
  if (in.bad()) throw std::runtime_error("cannot read " + name + ": read error");
  return text;
}

Problem ParseProblem(const std::string& text, const std::string& base_dir, const LoaderLimits& limits) {
  const Json j = ParseJsonText(text);
  JsonNode root(j, "", limits.max_abs_value);
  root.ExpectObject({"$schema", "name", "description", "source", "plant", "controller",
                     "simulation", "scenarios", "requirements", "designs", "variants", "uncertainty"});
  Problem pr;
  pr.name = root.At("name").String();
  RequireName(root.At("name"), pr.name);
  pr.description = root.String("description", std::string());
  if (root.Has("source")) root.At("source").String();
  if (root.Has("$schema")) root.At("$schema").String();

  // Plant.
  JsonNode pl = root.At("plant");
  if (!pl.is_object()) pl.Fail("must be an object, got " + TypeName(pl.json()));
  {
    const std::string type = pl.At("type").String();
    const auto parsed = TryParse<PlantType>(type);
    if (!parsed) pl.At("type").FailValue("must be one of " + ValidNames<PlantType>());
    pr.plant_type = *parsed;
  }
  if (pr.plant_type == PlantType::kQuarterCar) {
    pl.ExpectObject({"type", "description", "params", "tyre_lift_off", "bump_stop", "seat"});
    pl.String("description", std::string());
    pr.quarter_car = ReadQuarterCar(pl.At("params"));
    // Nonlinear elements of the quarter car (plant::QuarterCarParams): a tyre that lifts off and
    // a bump stop beyond the free travel.
    pr.quarter_car->tyre_lift_off = pl.Bool("tyre_lift_off", false);
    if (auto bs = pl.Get("bump_stop")) {
      const BumpStop stop = ReadBumpStop(*bs);
      pr.quarter_car->bump_stop_compression_m = stop.compression_m;
      pr.quarter_car->bump_stop_extension_m = stop.extension_m;
      pr.quarter_car->bump_stop_stiffness_N_per_m = stop.stiffness_N_per_m;
    }
    if (auto seat = pl.Get("seat")) pr.quarter_car->seat = ReadSeat(*seat);
    pr.plant = plant::QuarterCarModel(*pr.quarter_car);
    pr.roles = plant::QuarterCarRoles(*pr.quarter_car, pr.plant);
  } else if (pr.plant_type == PlantType::kHalfCar) {
    pl.ExpectObject({"type", "description", "source", "params", "tyre_lift_off", "bump_stop", "seat"});
    pl.String("description", std::string());
    pl.String("source", std::string());
    pr.half_car = ReadHalfCar(pl.At("params"));
    // Nonlinear elements of the half car (plant::HalfCarParams): both tyres lift off, and a
    // bump stop at each axle, the same at both ({compression_m, ...}) or per axle
    // ({"front": {...}, "rear": {...}}, either may be left out).
    pr.half_car->tyre_lift_off = pl.Bool("tyre_lift_off", false);
    if (auto bs = pl.Get("bump_stop")) {
      if (!bs->is_object()) bs->Fail("must be an object, got " + TypeName(bs->json()));
      auto set = [](const BumpStop& stop, plant::AxleParams* axle) {
        axle->bump_stop_compression_m = stop.compression_m;
        axle->bump_stop_extension_m = stop.extension_m;
        axle->bump_stop_stiffness_N_per_m = stop.stiffness_N_per_m;
      };
      if (bs->Has("front") || bs->Has("rear")) {
        bs->ExpectObject({"front", "rear", "description"});
        bs->String("description", std::string());
        if (auto fr = bs->Get("front")) set(ReadBumpStop(*fr), &pr.half_car->front);
        if (auto re = bs->Get("rear")) set(ReadBumpStop(*re), &pr.half_car->rear);
      } else {
        const BumpStop stop = ReadBumpStop(*bs);
        set(stop, &pr.half_car->front);
        set(stop, &pr.half_car->rear);
      }
    }
    if (auto seat = pl.Get("seat")) pr.half_car->seat = ReadSeat(*seat);
    if (!pr.half_car->seat && pl.At("params").Has("seat_position_m"))
      pl.At("params").At("seat_position_m").Fail("places a seat: needs /plant/seat");
    pr.plant = plant::HalfCarModel(*pr.half_car);
    pr.roles = plant::HalfCarRoles(*pr.half_car, pr.plant);
  } else {
    ReadStateSpace(pl, limits, &pr);
  }
  const auto& P = pr.plant;
  const std::optional<JsonNode> sample_time = pl.Get("sample_time_s");  // discrete plants only

  // Controller structure.
  if (auto c = root.Get("controller")) {
    c->ExpectObject({"integral_of", "max_force_N", "actuator", "description"});
    c->String("description", std::string());
    if (auto io = c->Get("integral_of")) {
      const auto names = io->StringList();
      for (size_t i = 0; i < names.size(); ++i) {
        const int idx = P.OutputIndex(names[i]);
        JsonNode at = io->is_string() ? *io : io->Index(i);
        if (idx < 0) at.FailValue("is not an output of the plant");
        if (P.F1.row(idx).norm() != 0) at.FailValue("depends on the road velocity and cannot be integrated");
        for (int prev : pr.controller.integral_outputs)
          if (prev == idx) at.FailValue("appears twice");
        pr.controller.integral_outputs.push_back(idx);
      }
    }
    if (auto mf = c->Get("max_force_N")) {
      Eigen::VectorXd v = mf->is_number() ? Eigen::VectorXd::Constant(P.num_inputs(), mf->Number()) : mf->Vector();
      if (v.size() != P.num_inputs())
        mf->Fail("has " + std::to_string(v.size()) + " entries, must have one per actuator (" +
                 std::to_string(P.num_inputs()) + ")");
      if ((v.array() <= 0).any()) mf->FailValue("must be > 0");
      pr.controller.max_force = v;
    }
    if (auto ac = c->Get("actuator")) ReadActuator(*ac, P, &pr.controller);
  }
  CheckStabilisable(pl, pr);

  // Simulation defaults.
  sim::SimulationOptions sim_defaults;
  metrics::StepMetricsOptions step_defaults;
  if (auto s = root.Get("simulation")) {
    s->ExpectObject({"horizon_s", "output_step_s", "engine", "rtol", "atol", "max_steps", "settling_band",
                     "absolute_band_m", "rise_time_limits", "cross_check", "cross_check_rtol", "csv_step_s", "parallel_scenarios"});
    sim_defaults = ReadSimulation(*s, sim_defaults, limits, sample_time);
    step_defaults.settling_band = s->Positive("settling_band", 0.02);
    if (step_defaults.settling_band >= 1) s->At("settling_band").FailValue("must be < 1");
    step_defaults.absolute_band = s->NonNegative("absolute_band_m", 0.0);
    ReadRiseTimeLimits(*s, step_defaults);
    pr.cross_check = s->Bool("cross_check", true);
    pr.cross_check_rtol = s->Positive("cross_check_rtol", pr.cross_check_rtol);
    if (pr.cross_check_rtol > 1e-2) s->At("cross_check_rtol").FailValue("must be <= 0.01");
    pr.csv_step_s = s->NonNegative("csv_step_s", 0.0);
    pr.parallel_scenarios = s->Bool("parallel_scenarios", false);
  }
  if (P.is_discrete()) sim_defaults.output_step_s = *P.sample_time_s;

  // Scenarios.
  if (auto sc = root.Get("scenarios")) {
    if (sc->Size() > static_cast<size_t>(limits.max_scenarios))
      sc->Fail("has more than " + std::to_string(limits.max_scenarios) + " scenarios");
    std::set<std::string> names;
    for (size_t i = 0; i < sc->Size(); ++i) {
      JsonNode s = sc->Index(i);
      s.ExpectObject({"name", "description", "channel", "input", "horizon_s", "output_step_s", "settling_band",
                      "absolute_band_m", "rise_time_limits", "y_final", "y_init"});
      Scenario out;
      out.name = s.At("name").String();
      RequireName(s.At("name"), out.name);
      if (!names.insert(out.name).second) s.At("name").FailValue("is used by another scenario");
      out.description = s.String("description", std::string());
      out.simulation = ReadSimulation(s, sim_defaults, limits, sample_time);
      if (P.is_discrete()) out.simulation.output_step_s = *P.sample_time_s;
      out.step_metrics = step_defaults;
      out.step_metrics.settling_band = s.Positive("settling_band", step_defaults.settling_band);
      if (out.step_metrics.settling_band >= 1) s.At("settling_band").FailValue("must be < 1");
      out.step_metrics.absolute_band = s.NonNegative("absolute_band_m", step_defaults.absolute_band);
      ReadRiseTimeLimits(s, out.step_metrics);
      out.y_final = ReadPerOutput(s, "y_final", P.output_names);
      out.y_init = ReadPerOutput(s, "y_init", P.output_names);
      // Channel: a disturbance (road) or an actuator input, by name. On a half car "road" (the
      // default) is both tyres' road: front_road now, rear_road wheelbase / speed later.
      const bool half_car = pr.plant_type == PlantType::kHalfCar;
      const std::string both_roads = "road";
      std::string ch = s.String("channel", half_car ? both_roads
                                                    : P.num_disturbances() ? P.disturbance_names[0] : P.input_names[0]);
      const bool delayed_road = half_car && ch == both_roads;
      const int di = delayed_road ? P.DisturbanceIndex("front_road") : P.DisturbanceIndex(ch), ui = P.InputIndex(ch);
      if (di >= 0) {
        out.channel = {sim::ChannelKind::kDisturbance, di};
        out.channel_unit = pr.plant_type != PlantType::kStateSpace ? "m" : "";
      } else if (ui >= 0) {
        out.channel = {sim::ChannelKind::kActuator, ui};
        out.channel_unit = pr.plant_type != PlantType::kStateSpace ? "N" : "";
      } else {
        std::string list = half_car ? both_roads + " (front_road, then rear_road delayed)" : std::string();
        for (const auto& d : P.disturbance_names) list += (list.empty() ? "" : ", ") + d;
        for (const auto& u : P.input_names) list += (list.empty() ? "" : ", ") + u;
        s.At("channel").FailValue("must name a disturbance or an input of the plant (" + list + ")");
      }
      out.channel_name = ch;
      out.input = ReadInput(s.At("input"), base_dir, out.simulation, limits, &out);
      out.input_amplitude = out.input.MaxAbs();
      if (delayed_road) {
        // The rear tyre meets the road the front met (a + b) / v later: v is the ISO 8608 road's
        // own speed, or the plant's travel speed for every other input.
        const double v = out.random_road ? out.random_road->speed_m_per_s : pr.half_car->travel_speed_m_per_s;
        if (!(v > 0))
          s.Fail("a half-car scenario on the channel \"road\" needs the travel speed for the rear road's delay: "
                 "/plant/params/travel_speed_kmh (or an iso8608 input, which has its own speed)");
        DelayedChannel dc;
        dc.channel = {sim::ChannelKind::kDisturbance, P.DisturbanceIndex("rear_road")};
        dc.channel_name = "rear_road";
        dc.delay_s = pr.half_car->wheelbase_m() / v;
        if (!std::isfinite(dc.delay_s)) {
          std::ostringstream os;
          os << "the rear road's delay (a + b) / v = " << pr.half_car->wheelbase_m() << " m / " << v
             << " m/s is not finite: the travel speed must be larger";
          s.Fail(os.str());
        }
        dc.input = road::Delayed(out.input, dc.delay_s);
        out.delayed = std::move(dc);
      }
      pr.scenarios.push_back(std::move(out));
    }
  }

  // Designs.
  const int nz = P.num_states() + pr.controller.num_integrators();
  if (auto ds = root.Get("designs")) {
    if (ds->Size() > static_cast<size_t>(limits.max_designs))
      ds->Fail("has more than " + std::to_string(limits.max_designs) + " designs");
    std::set<std::string> names;
    for (size_t i = 0; i < ds->Size(); ++i) {
      JsonNode d = ds->Index(i);
      if (!d.is_object()) d.Fail("must be an object, got " + TypeName(d.json()));
      DesignSpec out;
      out.name = d.At("name").String();
      RequireName(d.At("name"), out.name);
      if (!names.insert(out.name).second) d.At("name").FailValue("is used by another design");
      const std::string method = d.String("method", std::string("given"));
      const auto parsed = TryParse<DesignMethod>(method);
      if (!parsed) d.At("method").FailValue("must be one of " + ValidNames<DesignMethod>());
      out.method = *parsed;
      out.description = d.String("description", std::string());
      if (out.method == DesignMethod::kGiven) {
        d.ExpectObject({"name", "method", "description", "K"});
        JsonNode kn = d.At("K");
        out.K = kn.Matrix();
        if (out.K.rows() != P.num_inputs() || out.K.cols() != nz)
          kn.Fail("is " + std::to_string(out.K.rows()) + " x " + std::to_string(out.K.cols()) +
                  ", must be " + std::to_string(P.num_inputs()) + " x " + std::to_string(nz) +
                  " (one row per actuator, one column per gain coordinate)");
      } else if (out.method == DesignMethod::kLqr) {
        d.ExpectObject({"name", "method", "description", "Q", "R", "N", "bryson", "sample_time_s",
                        "discretize_weights"});
        out.lqr = ReadLqr(d, pr, nz);
      } else if (out.method == DesignMethod::kTune) {
        d.ExpectObject({"name", "method", "description", "algorithm", "local_algorithm", "start",
                        "start_K", "max_evaluations", "max_wall_time_s", "xtol_rel", "ftol_rel", "seed",
                        "starts", "bound_factor", "start_spread", "initial_step"});
        out.tune = ReadTune(d, nz, P.num_inputs());
      } else if (out.method == DesignMethod::kPareto) {
        d.ExpectObject({"name", "method", "description", "objectives", "algorithm", "population", "generations",
                        "points", "tuner", "local_algorithm", "start", "start_K", "max_evaluations",
                        "max_wall_time_s", "xtol_rel", "ftol_rel", "seed", "bound_factor", "reference_point"});
        out.pareto = ReadPareto(d, pr, nz, P.num_inputs());
      } else {
        d.ExpectObject({"name", "method", "description", "poles"});
        out.place = ReadPlace(d.At("poles"), nz);
      }
      pr.designs.push_back(std::move(out));
    }
  }
  // Tuner starts must name an earlier closed-form design.
  for (size_t i = 0; i < pr.designs.size(); ++i) {
    const auto& d = pr.designs[i];
    const TuneSpec* t = d.tune ? &*d.tune : d.pareto ? &d.pareto->tune : nullptr;
    if (!t || t->start == "given") continue;
    const auto* s = pr.FindDesign(t->start);
    JsonNode at = root.At("designs").Index(i).At("start");
    if (!s) at.FailValue("must name a design of this problem or be \"given\" with start_K");
    if (!IsClosedForm(s->method))
      at.FailValue("must name a closed-form design (given, lqr, place), not a " + std::string(ToString(s->method)) + " design");
    if (d.pareto && (s->method == DesignMethod::kGiven ? s->K : Eigen::MatrixXd()).size() > 0 && s->K.isZero(0))
      at.FailValue("is a zero gain: a front varies the non-zero entries of its start gain");
  }
  if (auto vs = root.Get("variants")) pr.variants = ReadVariants(*vs, pr);
  if (auto u = root.Get("uncertainty")) pr.uncertainty = ReadUncertainty(*u, pr);
  if (auto rq = root.Get("requirements")) pr.requirements = ReadRequirements(*rq, pr);
  if (pr.uncertainty && pr.requirements.objective.empty())
    root.At("uncertainty").Fail("a Monte Carlo report needs /requirements (its yield is the share of samples meeting them)");
  for (size_t i = 0; i < pr.designs.size(); ++i) {
    if (pr.designs[i].tune && pr.designs[i].tune->algorithm == "ipopt" && pr.plant_type == PlantType::kHalfCar)
      root.At("designs").Index(i).At("algorithm").FailValue(
          "differentiates single-channel loops: a half car (two roads, the rear delayed) needs an NLopt or GT_ algorithm");
    if (pr.designs[i].tune && pr.requirements.objective.empty())
      root.At("designs").Index(i).Fail("a tune design needs /requirements/objective");
    if (pr.designs[i].tune && pr.designs[i].tune->algorithm == "ipopt" &&
        pr.requirements.over_variants != VariantAggregate::kNominal)
      root.At("designs").Index(i).At("algorithm").FailValue(
          "optimises smooth surrogates of the nominal plant only: requirements over_variants \"" +
          std::string(ToString(pr.requirements.over_variants)) + "\" need an NLopt or GT_ algorithm");
    if (pr.designs[i].tune && pr.designs[i].tune->algorithm == "ipopt" &&
        (!pr.plant.elements.empty() || pr.controller.has_actuator_dynamics() || pr.plant.seat))
      root.At("designs").Index(i).At("algorithm").FailValue(
          "differentiates the loop of an ideal actuator and a linear plant without a seat: a plant with tyre_lift_off, "
          "a bump_stop or a seat, or a controller with actuator dynamics, needs an NLopt or GT_ algorithm");
  }
  return pr;
}

Problem LoadProblemFile(const std::string& path, const LoaderLimits& limits) {
  const std::string text = ReadTextFileGuarded(path, "problem file", kMaxProblemFileBytes);
  const std::string dir = std::filesystem::path(path).parent_path().string();
  Problem pr = ParseProblem(text, dir.empty() ? "." : dir, limits);
  pr.source_path = path;
  pr.source_sha256 = Sha256Hex(text);
  return pr;
}

}  // namespace gaintune::io
