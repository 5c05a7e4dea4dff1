// libFuzzer target: the closed-form designs and the CSV road reader on arbitrary bytes.
//   byte 0 % 7 picks the mode, byte 1 gives n = 1 + b % 6, byte 2 gives m = 1 + b % 3; the rest
//   are matrix entries, two bytes each: mantissa int8 / 16 times 2^(b % 101 - 50) (zeros, signs,
//   and 30 decades each side, so badly scaled and structurally singular matrices are common).
//   0 ContinuousLqr(A, B, L L', P P' + c I, N)     1 DiscreteLqr(A, B, ...)
//   2 LqrdWeights(A, B, Q, R, N, Ts) + DiscreteLqr  3 PlacePoles(A, B, poles)
//   4 CheckStabilisability (continuous and discrete) and ClassifyModes on all modes
//   5 ZohDiscretize                                  6 the CSV reader: the bytes after byte 0 are
//     the file of a csv road input of a fixed problem, loaded by io::ParseProblem.
// Bad input must come back as std::invalid_argument or std::runtime_error; anything else escaping,
// a crash, a sanitizer report, a leak, a hang or a blown memory limit is a finding. A gain that is
// returned must be finite and of the right size (checked with __builtin_trap).
#include <unistd.h>

#include <cmath>
#include <complex>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>

#include <Eigen/Dense>

#include "gaintune/core/linalg.h"
#include "gaintune/design/lqr.h"
#include "gaintune/design/pole_placement.h"
#include "gaintune/io/problem_file.h"

namespace {

using Eigen::MatrixXd;

struct Reader {
  const uint8_t* data;
  size_t size, pos;
  uint8_t Byte() { return pos < size ? data[pos++] : 0; }
  double Value() {
    const int mant = static_cast<int8_t>(Byte());
    const int exp = Byte() % 101 - 50;
    return std::ldexp(mant / 16.0, exp);
  }
  MatrixXd Matrix(Eigen::Index r, Eigen::Index c) {
    MatrixXd M(r, c);
    for (Eigen::Index i = 0; i < r; ++i)
      for (Eigen::Index j = 0; j < c; ++j) M(i, j) = Value();
    return M;
  }
};

void Check(bool ok) {
  if (!ok) __builtin_trap();
}

void CheckGain(const MatrixXd& K, Eigen::Index m, Eigen::Index n) {
  Check(K.rows() == m && K.cols() == n && K.allFinite());
}

void Csv(const uint8_t* data, size_t size) {
  static const std::string dir = [] {
    char tmpl[] = "/tmp/gaintune_design_fuzz_XXXXXX";
    const char* d = mkdtemp(tmpl);
    return std::string(d ? d : "/tmp");
  }();
  const std::string path = dir + "/road.csv";
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) return;
  std::fwrite(data, 1, size, f);
  std::fclose(f);
  static const std::string problem = R"({
    "name": "csv_fuzz",
    "plant": {"type": "quarter_car", "params": {"sprung_mass_kg": 700, "unsprung_mass_kg": 90,
      "suspension_stiffness_N_per_m": 62000, "suspension_damping_Ns_per_m": 500,
      "tyre_stiffness_N_per_m": 570000, "tyre_damping_Ns_per_m": 22500}},
    "simulation": {"horizon_s": 1},
    "scenarios": [{"name": "road", "channel": "road",
                   "input": {"type": "csv", "file": "road.csv", "time_column": 0, "value_column": 1}}],
    "designs": [{"name": "passive", "K": [[0, 0, 0, 0]]}]
  })";
  try {
    gaintune::io::ParseProblem(problem, dir);
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
}

void Designs(Reader& in, int mode) {
  namespace d = gaintune::design;
  const Eigen::Index n = 1 + in.Byte() % 6, m = 1 + in.Byte() % 3;
  const MatrixXd A = in.Matrix(n, n), B = in.Matrix(n, m);
  const MatrixXd L = in.Matrix(n, n), P = in.Matrix(m, m);
  const double c = std::abs(in.Value());
  const MatrixXd Q = L * L.transpose();
  const MatrixXd R = P * P.transpose() + c * MatrixXd::Identity(m, m);
  const bool has_n = in.Byte() % 4 == 0;
  const MatrixXd N = has_n ? in.Matrix(n, m) : MatrixXd();
  switch (mode) {
    case 0: CheckGain(d::ContinuousLqr(A, B, Q, R, N).K, m, n); break;
    case 1: CheckGain(d::DiscreteLqr(A, B, Q, R, N).K, m, n); break;
    case 2: {
      const double Ts = std::ldexp(1.0, in.Byte() % 25 - 12);
      const d::DiscreteWeights w = d::LqrdWeights(A, B, Q, R, N, Ts);
      Check(w.Qd.allFinite() && w.Rd.allFinite() && w.Nd.allFinite() && w.Ad.allFinite());
      CheckGain(d::DiscreteLqr(w.Ad, w.Bd, w.Qd, w.Rd, w.Nd).K, m, n);
      break;
    }
    case 3: {
      Eigen::VectorXcd poles(n);
      for (Eigen::Index i = 0; i < n; ++i) {
        const double re = in.Value();
        if (i + 1 < n && in.Byte() % 2) {
          const double im = in.Value();
          poles(i) = {re, im};
          poles(i + 1) = {re, -im};
          ++i;
        } else {
          poles(i) = re;
        }
      }
      CheckGain(d::PlacePoles(A, B, poles).K, m, n);
      break;
    }
    case 4: {
      for (bool discrete : {false, true}) {
        const gaintune::linalg::StabilisabilityVerdict v = gaintune::linalg::CheckStabilisability(A, B, discrete);
        Check((v.kind == gaintune::linalg::StabilisabilityVerdict::kStabilisable) == v.message.empty());
      }
      for (const gaintune::linalg::ModeTest& t : gaintune::linalg::ClassifyModes(A, B)) Check(t.rho >= 0 && t.rho <= 1);
      break;
    }
    default: {
      const d::Discretization z = d::ZohDiscretize(A, B, std::ldexp(1.0, in.Byte() % 25 - 12));
      (void)z;
      break;
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const int mode = data[0] % 7;
  if (mode == 6) {
    Csv(data + 1, size - 1);
    return 0;
  }
  Reader in{data, size, 1};
  try {
    Designs(in, mode);
  } catch (const std::invalid_argument&) {
  } catch (const std::runtime_error&) {
  }
  return 0;
}
