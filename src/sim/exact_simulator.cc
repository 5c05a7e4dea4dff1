// Exact propagation of xi' = Acl xi + bcl s(t) over each piece of the input.
//
// Inside a piece s(t + sigma) = p(t) + c1 sigma + a sin(theta + omega sigma) is itself the output
// of a small autonomous system, so w = [xi; p; c1; a sin(theta); a cos(theta)] obeys w' = G w,
//   G = [[Acl, b, 0, b, 0], [0, 0, 1, 0, 0], [0, 0, 0, 0, 0], [0, 0, 0, 0, omega], [0, 0, 0, -omega, 0]]
// (the last two rows and columns are dropped for a piece without sinusoid), and
// w(t + h) = e^{G h} w(t) exactly (Van Loan). The input part of w is known in closed form at
// every grid time, so only the xi rows of e^{G j h} are needed.
//
// Speed: a run of L full grid steps inside one piece is done in blocks of kBlock steps. The rows
// S_j = [e^{G j h}]_{xi rows}, j = 1..kBlock, are stacked into one (kBlock N) x Na matrix; the
// block-start states are propagated serially with S_kBlock (L / kBlock small products), and then
// every sample of the run comes out of ONE matrix product S [w_k0, w_k0+B, ...], written straight
// into the trajectory (its column-major layout is exactly the stacked layout). This replaces L
// latency-bound matrix-vector products by a throughput-bound GEMM. The exponentials are kept
// between calls while Acl, bcl and the grid step are unchanged (several scenarios of one
// candidate share them). Partial steps at breakpoints off the grid use one exponential each.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <deque>
#include <limits>
#include <sstream>
#include <string>
#include <vector>


#include "gaintune/sim/simulator.h"
#include "gaintune/core/dense.h"
#include "core/kernels.h"
#include "sim/grid_walk.h"

namespace gaintune::sim {
namespace {

// Grid steps per block: S_j costs kBlock small matrix products per new loop; the serial part of
// the propagation costs 1 / kBlock of a step-by-step recursion.
constexpr int kBlock = 16;
// The selective path stacks output rows only (r Na numbers per step instead of N Na), so a longer
// block is cheap; its serial part is then 1 / 64 of the steps. A power of two (E^B by squaring).
constexpr int kRowBlock = 64;
constexpr int kRowBlockLog2 = 6;
// Runs shorter than this are stepped one sample at a time (the stacked rows would not pay off).
constexpr int kShortRun = 16;

// A sampled road's block (SimulateRows): its Toeplitz part costs r B multiply-adds a sample, its
// serial part N^2 / B. Stretches shorter than two blocks are stepped.
constexpr int kSampledBlock = 16;
constexpr int kMinStretch = 2 * kSampledBlock;

// The wall-time bound of one run (SimulationOptions::max_wall_time_s), read every `every` calls.
class WallClock {
 public:
  WallClock(double limit_s, long every) : start_(std::chrono::steady_clock::now()), limit_(limit_s), every_(every) {}
  bool Over() {
    if (++calls_ % every_ != 0) return false;
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count() > limit_;
  }
  // Marks st as stopped at its wall-time bound at time `at`.
  void Stopped(const char* engine, double at, double horizon, SimulationStatus* st) const {
    st->ok = false;
    st->work_bound_reached = true;
    st->failed_at_s = at;
    st->message = Message(engine, at, horizon);
  }
  std::string Message(const char* engine, double at, double horizon) const {
    std::ostringstream os;
    os << "the " << engine << " engine stopped at its wall-time bound of " << limit_
       << " s (SimulationOptions::max_wall_time_s) at t = " << at << " s of " << horizon << " s";
    return os.str();
  }
 private:
  std::chrono::steady_clock::time_point start_;
  double limit_;
  long every_, calls_ = 0;
};

int AugmentedSize(int N, bool sinusoid) { return AugmentedInputSize(N, sinusoid); }

}  // namespace

long OutputGridSize(double horizon_s, double dt) { return static_cast<long>(std::ceil(horizon_s / dt - 1e-9)) + 1; }

void OutputGrid(double horizon_s, double dt, Eigen::VectorXd* t) {
  const long K = OutputGridSize(horizon_s, dt);
  t->resize(K);
  for (long k = 0; k < K; ++k) (*t)(k) = std::min(k * dt, horizon_s);
}

// Input-generator states appended to xi: p, c1 (always) and a sin(theta), a cos(theta).
int AugmentedInputSize(int num_states, bool sinusoid) { return num_states + (sinusoid ? 4 : 2); }

void InputGeneratorStep(const Eigen::MatrixXd& Acl, const Eigen::VectorXd& bcl, double h, bool sinusoid, double omega,
                        Eigen::MatrixXd* M) {
  const int N = static_cast<int>(Acl.rows());
  const int Na = AugmentedInputSize(N, sinusoid);
  M->setZero(Na, Na);
  M->topLeftCorner(N, N) = Acl * h;
  M->block(0, N, N, 1) = bcl * h;
  (*M)(N, N + 1) = h;
  if (sinusoid) {
    M->block(0, N + 2, N, 1) = bcl * h;
    (*M)(N + 2, N + 3) = omega * h;
    (*M)(N + 3, N + 2) = -omega * h;
  }
}

struct ExactSimulator::Cache {
  struct Entry {
    double h = 0, omega = 0;
    bool sinusoid = false;
    Eigen::MatrixXd T;  // e^{G h}, xi rows only: N x Na
    Eigen::MatrixXd S;  // full grid steps only: rows of e^{G j h}, j = 1..kBlock, (kBlock N) x Na
  };
  std::deque<Entry> entries;  // full grid steps, one per distinct omega (references stay valid)
  // Partial steps at breakpoints off the grid, the recent ones kept: a delayed road (a half
  // car's rear) has its breakpoints at one fixed offset from the grid, so every step splits into
  // the same two lengths, up to the rounding of the times they join. Lengths within 16 ulp of
  // the time share one exponential. The first partials_used belong to the current loop; the
  // storage is kept across loops (no allocation per gain).
  std::vector<Entry> partials;
  size_t partials_used = 0, next_partial = 0;
  Eigen::MatrixXd Acl, M, E, P, Pn;
  Eigen::VectorXd bcl;
  Eigen::MatrixXd key_Acl;    // loop the entries were computed for
  Eigen::VectorXd key_bcl;
  Eigen::VectorXd w, next;
  Eigen::MatrixXd starts;     // block-start augmented states of a run, Na x blocks

  // Selective path (SimulateRows): per full-step entry, the selected output rows stacked.
  struct RowEntry {
    double h = 0, omega = 0;
    bool sinusoid = false;
    Eigen::MatrixXd H;                 // the rows these were computed for: r x Na
    int ry = 0;                        // the first ry rows of H are rows of Y, the others of U
    Eigen::MatrixXd Ry, Ru;            // rows of H e^{G j h}, j = 1..kRowBlock: (kRowBlock ry) x Na, U likewise
    Eigen::MatrixXd TB;                // xi rows of e^{G kRowBlock h}: N x Na
    std::vector<Eigen::MatrixXd> pow;  // e^{G 2^i h}, i = 0..log2(kRowBlock)
    std::vector<std::pair<int, Eigen::MatrixXd>> tails;  // xi rows of e^{G j h} for run tails j
  };
  std::deque<RowEntry> row_entries;  // the first row_used belong to the current loop
  size_t row_used = 0;
  Eigen::MatrixXd Ccl_rows, Hrows, Hx;   // selected rows: r x N, their augmented form r x Na
  Eigen::MatrixXd E1T;                   // RowFull's grid-step exponential, transposed
  Eigen::VectorXd dcl_rows, d1_rows;
  Eigen::VectorXd xcur;
  Entry step;          // one full grid step of a polynomial piece (short runs), valid if step_h > 0
  double step_h = -1;
  // A sampled road (SimulateRows): pieces of one grid step each, kSampledBlock of them to a
  // block. With the grid step xi+ = Phi xi + Gm [p; c1] (T = [Phi, Gm]) and the selected rows
  // y = Hxx xi + hs s (Hx = [Hxx, hs]), the j-th sample of a block from xi0 is
  //   y_j = Hxx Phi^j xi0 + sum_{i<j} Hxx Phi^(j-1-i) Gm [p_i; c1_i] + hs s_j,
  // so every sample of every block comes from two products, O X0 + Tz U, and the block starts
  // from xi0' = Phi^B xi0 + G U (a product for all blocks, then one N x N step per block).
  struct Sampled {
    bool valid = false;
    double h = 0;
    Eigen::MatrixXd Hx;    // the rows these were computed for
    Eigen::MatrixXd O;     // Hxx Phi^j, j = 1..B: (B r) x N
    Eigen::MatrixXd Tz;    // block (j-1, i) = Hxx Phi^(j-1-i) Gm for i < j: (B r) x 2B
    Eigen::MatrixXd G;     // block i = Phi^(B-1-i) Gm: N x 2B
    Eigen::MatrixXd PhiB;  // Phi^B
  } sampled;
  std::vector<double> sUbuf;  // a stretch's step inputs, 2 kSampledBlock a block
  Eigen::MatrixXd sX0, sGU, sY;

  void Generator(double h, bool sinusoid, double omega) { InputGeneratorStep(Acl, bcl, h, sinusoid, omega, &M); }

  void Compute(double h, bool sinusoid, double omega, bool stacked, Entry* e) {
    const int N = static_cast<int>(Acl.rows());
    Generator(h, sinusoid, omega);
    BalancedMatrixExponential(M, E);
    e->h = h;
    e->omega = omega;
    e->sinusoid = sinusoid;
    e->T = E.topRows(N);
    if (!stacked) return;
    const int Na = static_cast<int>(E.rows());
    e->S.resize(static_cast<Eigen::Index>(kBlock) * N, Na);
    P = E;  // e^{G j h}
    e->S.topRows(N) = P.topRows(N);
    for (int j = 2; j <= kBlock; ++j) {
      Pn.resize(Na, Na);
      kernels::Product(P, E, Pn);
      P.swap(Pn);
      e->S.middleRows(static_cast<Eigen::Index>(j - 1) * N, N) = P.topRows(N);
    }
  }

  // Drops the exponentials when the loop or its input vector changed.
  void Key() {
    if (key_Acl.rows() == Acl.rows() && key_Acl.cols() == Acl.cols() && key_bcl.size() == bcl.size() &&
        key_Acl == Acl && key_bcl == bcl)
      return;
    entries.clear();
    partials_used = 0;
    next_partial = 0;
    row_used = 0;
    step_h = -1;
    sampled.valid = false;
    key_Acl = Acl;
    key_bcl = bcl;
  }

  const Entry& Full(double h, bool sinusoid, double omega) {
    for (const auto& e : entries)
      if (e.h == h && e.sinusoid == sinusoid && (!sinusoid || e.omega == omega)) return e;
    entries.emplace_back();
    Compute(h, sinusoid, omega, true, &entries.back());
    return entries.back();
  }

  // The augmented output rows H = [Hx, hs, 0 (, hs, 0)] of the selected rows: the input s is the
  // generator's p (+ a sin(theta)).
  void AugmentRows(bool sinusoid) {
    const int N = static_cast<int>(Acl.rows());
    const Eigen::Index r = Hx.rows();
    Hrows.setZero(r, AugmentedSize(N, sinusoid));
    Hrows.leftCols(N) = Hx.leftCols(N);
    Hrows.col(N) = Hx.col(N);
    if (sinusoid) Hrows.col(N + 2) = Hx.col(N);
  }

  RowEntry& RowFull(double h, bool sinusoid, double omega, int ry) {
    AugmentRows(sinusoid);
    for (size_t k = 0; k < row_used; ++k) {
      RowEntry& e = row_entries[k];
      if (e.h == h && e.sinusoid == sinusoid && (!sinusoid || e.omega == omega) && e.ry == ry &&
          e.H.rows() == Hrows.rows() && e.H.cols() == Hrows.cols() && e.H == Hrows)
        return e;
    }
    // A new entry, in recycled storage when a previous loop left one (no allocation per gain).
    if (row_used == row_entries.size()) row_entries.emplace_back();
    RowEntry& e = row_entries[row_used++];
    const int N = static_cast<int>(Acl.rows());
    Generator(h, sinusoid, omega);
    e.h = h;
    e.omega = omega;
    e.sinusoid = sinusoid;
    e.H = Hrows;
    e.ry = ry;
    e.tails.clear();
    if (e.pow.size() != kRowBlockLog2 + 1) e.pow.resize(kRowBlockLog2 + 1);
    BalancedMatrixExponential(M, e.pow[0]);
    const Eigen::MatrixXd& E1 = e.pow[0];
    const Eigen::Index r = Hrows.rows(), ru = r - ry, Na = E1.rows();
    e.Ry.resize(kRowBlock * ry, Na);
    e.Ru.resize(kRowBlock * ru, Na);
    // Rows of H e^{G j h}, j = 1..kRowBlock: each output row times E1, kRowBlock times, in plain
    // loops (Eigen's dynamic row-times-matrix costs more in dispatch than its 49 multiply-adds).
    double cur[64], nxt[64];
    const bool small = Na <= 64;
    if (small) E1T = E1.transpose();
    for (Eigen::Index i = 0; i < r && small; ++i) {
      for (Eigen::Index c = 0; c < Na; ++c) cur[c] = Hrows(i, c);
      const bool is_y = i < ry;
      Eigen::MatrixXd& R = is_y ? e.Ry : e.Ru;
      const Eigen::Index rr = is_y ? ry : ru, i0 = is_y ? i : i - ry, ld = R.rows();
      double* out = R.data();
      for (int j = 1; j <= kRowBlock; ++j) {
        // nxt_c = 0 + cur_0 E1(0, c) + cur_1 E1(1, c) + ..., in that order: E1' cur.
        kernels::MatVec(E1T, cur, nxt);
        const Eigen::Index row = (j - 1) * rr + i0;
        for (Eigen::Index c = 0; c < Na; ++c) {
          out[c * ld + row] = nxt[c];
          cur[c] = nxt[c];
        }
      }
    }
    if (!small) {
      Eigen::MatrixXd Rj = Hrows * E1, Rn;  // H e^{G j h}
      for (int j = 1; j <= kRowBlock; ++j) {
        if (j > 1) {
          Rn.noalias() = Rj * E1;
          Rj.swap(Rn);
        }
        e.Ry.middleRows((j - 1) * ry, ry) = Rj.topRows(ry);
        e.Ru.middleRows((j - 1) * ru, ru) = Rj.bottomRows(ru);
      }
    }
    for (int i = 1; i <= kRowBlockLog2; ++i) {
      e.pow[i].resize(Na, Na);
      kernels::Product(e.pow[i - 1], e.pow[i - 1], e.pow[i]);
    }
    e.TB = e.pow[kRowBlockLog2].topRows(N);
    return e;
  }

  // xi rows of e^{G j h}, 1 <= j < kRowBlock, from the binary powers (kept per entry).
  // xi over [t, t + h] inside piece p (a step that ends off the grid): one exponential.
  void PartialStep(const road::SignalPiece& p, double t, double h, Eigen::VectorXd* xi);

  static const Eigen::MatrixXd& Tail(RowEntry* e, int j, int N) {
    for (const auto& t : e->tails)
      if (t.first == j) return t.second;
    Eigen::MatrixXd P;
    for (int i = 0; i < kRowBlockLog2; ++i)
      if (j & (1 << i)) P = P.size() == 0 ? e->pow[i] : Eigen::MatrixXd(P * e->pow[i]);
    e->tails.emplace_back(j, P.topRows(N));
    return e->tails.back().second;
  }
};

namespace {

// The piece that holds t (the last one starting at or before t), from a hint at or before it:
// the convention of FillInput and Signal::Value.
int PieceHolding(const std::vector<road::SignalPiece>& pieces, double t, int hint) {
  int p = std::max(hint, 0);
  while (p + 1 < static_cast<int>(pieces.size()) && pieces[p + 1].start_s <= t) ++p;
  return p;
}

// s(t_k) and s'(t_k), walking the pieces once (the same values as Signal::Value / Derivative
// on an increasing grid).
void FillInput(const road::Signal& input, Trajectory* traj) {
  const int K = traj->num_samples();
  traj->s.resize(K);
  traj->ds.resize(K);
  const auto& pieces = input.pieces();
  const int P = static_cast<int>(pieces.size());
  int piece = 0;
  for (int k = 0; k < K; ++k) {
    const double t = traj->t(k);
    if (P == 0 || t < 0) {
      traj->s(k) = 0;
      traj->ds(k) = 0;
      continue;
    }
    while (piece + 1 < P && pieces[piece + 1].start_s <= t) ++piece;
    const road::SignalPiece& p = pieces[piece];
    if (p.amplitude == 0) {  // road::PieceValue / PieceDerivative of a polynomial piece, inline
      traj->s(k) = p.c0 + p.c1 * (t - p.start_s);
      traj->ds(k) = p.c1;
    } else {
      traj->s(k) = road::PieceValue(p, t);
      traj->ds(k) = road::PieceDerivative(p, t);
    }
  }
}

// s'(t_k) alone, as FillInput gives it (the selective path's d1 term needs no s).
void FillDerivative(const road::Signal& input, Trajectory* traj) {
  const int K = traj->num_samples();
  traj->ds.resize(K);
  const auto& pieces = input.pieces();
  const int P = static_cast<int>(pieces.size());
  const double* t = traj->t.data();
  double* ds = traj->ds.data();
  int piece = 0;
  for (int k = 0; k < K; ++k) {
    if (P == 0 || t[k] < 0) {
      ds[k] = 0;
      continue;
    }
    while (piece + 1 < P && pieces[piece + 1].start_s <= t[k]) ++piece;
    const road::SignalPiece& p = pieces[piece];
    ds[k] = p.amplitude == 0 ? p.c1 : road::PieceDerivative(p, t[k]);
  }
}

}  // namespace

void ExactSimulator::Cache::PartialStep(const road::SignalPiece& p, double t, double h, Eigen::VectorXd* xi) {
  const bool sinusoid = p.amplitude != 0;
  const double omega = sinusoid ? p.omega : 0.0;
  const double tol = 16 * std::numeric_limits<double>::epsilon() * std::max(std::abs(t) + h, 1e-300);
  const Entry* e = nullptr;
  for (size_t k = 0; k < partials_used && !e; ++k) {
    const Entry& c = partials[k];
    if (c.sinusoid == sinusoid && c.omega == omega && std::abs(c.h - h) <= tol) e = &c;
  }
  if (!e) {
    constexpr size_t kPartials = 8;
    Entry* slot;
    if (partials_used < kPartials) {
      if (partials_used == partials.size()) partials.emplace_back();
      slot = &partials[partials_used++];
    } else {
      slot = &partials[next_partial];
      next_partial = (next_partial + 1) % kPartials;
    }
    Compute(h, sinusoid, omega, false, slot);
    e = slot;
  }
  walk::Augment(p, t, sinusoid, *xi, &w);
  next.noalias() = e->T * w;
  xi->swap(next);
}

SimulationStatus ExactSimulator::Simulate(const LoopModel& model, const road::Signal& input,
                                          const SimulationOptions& options, Trajectory* traj,
                                          const OutputSelection* selection) {
  options.Validate();
  if (model.two_inputs() || model.has_hydraulics()) {
    SimulationStatus st;
    st.ok = false;
    st.engine = "exact";
    st.message = model.has_hydraulics()
                     ? "the exact engine integrates linear loops: a hydraulic actuator needs engine cvode"
                     : "the exact engine takes one input: a loop with two inputs needs engine cvode";
    return st;
  }
  if (!cache_) cache_ = std::make_shared<Cache>();
  if (selection && !model.discrete) return SimulateRows(model, input, options, *selection, traj);
  Cache& c = *cache_;
  traj->rows.clear();
  SimulationStatus st;
  const int N = model.num_states();

  if (model.discrete) {
    // x[k+1] = A0 x + Bu sat(Cu x + du s[k]) + b0 s[k] on the plant's own sample times.
    st.engine = "discrete";
    OutputGrid(options.horizon_s, model.sample_time_s, &traj->t);
    FillInput(input, traj);
    const int K = traj->num_samples();
    traj->xi.resize(N, K);
    traj->xi.col(0).setZero();
    Eigen::VectorXd u(model.num_inputs());
    WallClock clock(options.max_wall_time_s, 4096);
    for (int k = 0; k + 1 < K; ++k) {
      if (clock.Over()) {
        clock.Stopped("discrete", traj->t(k), options.horizon_s, &st);
        traj->xi.rightCols(K - k - 1).setConstant(NAN);
        break;
      }
      u.noalias() = model.Cu * traj->xi.col(k);
      u += model.du * traj->s(k);
      if (model.saturates()) u = u.cwiseMax(-model.umax).cwiseMin(model.umax);
      traj->xi.col(k + 1).noalias() = model.A0 * traj->xi.col(k);
      traj->xi.col(k + 1).noalias() += model.Bu * u;
      traj->xi.col(k + 1) += model.b0 * traj->s(k);
    }
    if (st.ok) st.steps = K - 1;
    // Discrete signals have no derivative term.
    traj->ds.setZero();
    FillOutputs(model, traj, selection);
    return st;
  }

  st.engine = "exact";
  model.Linear(&c.Acl, &c.bcl, nullptr, nullptr);
  c.Key();
  OutputGrid(options.horizon_s, options.output_step_s, &traj->t);
  const int K = traj->num_samples();
  traj->xi.resize(N, K);
  traj->xi.col(0).setZero();
  const auto& pieces = walk::PiecesOrZero(input);
  const double dt = options.output_step_s;
  Eigen::VectorXd xi = Eigen::VectorXd::Zero(N);  // state at time t (between grid points)

  // L full grid steps from sample k (state in traj->xi.col(k)) inside piece `piece`.
  auto run = [&](int k, int L, int piece) {
    const road::SignalPiece& p = pieces[piece];
    const bool sinusoid = p.amplitude != 0;
    const Cache::Entry& e = c.Full(dt, sinusoid, sinusoid ? p.omega : 0.0);
    const int Na = static_cast<int>(e.S.cols());
    const int nblocks = (L + kBlock - 1) / kBlock;
    c.starts.resize(Na, nblocks);
    const auto SB = e.S.bottomRows(N);
    for (int b = 0; b < nblocks; ++b) {
      const int kb = k + b * kBlock;
      Eigen::VectorXd& w = c.w;
      if (b == 0) {
        walk::Augment(p, traj->t(kb), sinusoid, traj->xi.col(kb), &w);
      } else {
        c.next.resize(N);
        kernels::MatVec(SB, c.starts.col(b - 1).data(), c.next.data());
        walk::Augment(p, traj->t(kb), sinusoid, c.next, &w);
      }
      c.starts.col(b) = w;
    }
    // Every sample of the full blocks in one product, straight into the trajectory.
    const int full = L / kBlock;
    double* out = traj->xi.data() + static_cast<Eigen::Index>(k + 1) * N;
    if (full > 0) {
      Eigen::Map<Eigen::MatrixXd> X(out, static_cast<Eigen::Index>(kBlock) * N, full);
      kernels::Product(e.S, c.starts.leftCols(full), X);
    }
    const int rest = L - full * kBlock;
    if (rest > 0) {
      Eigen::Map<Eigen::VectorXd> x(out + static_cast<Eigen::Index>(full) * kBlock * N,
                                    static_cast<Eigen::Index>(rest) * N);
      x.noalias() = e.S.topRows(static_cast<Eigen::Index>(rest) * N) * c.starts.col(full);
    }
    st.steps += L;
    xi = traj->xi.col(k + L);
    return xi.allFinite();
  };
  // One partial step of length h from t (breakpoints off the grid).
  auto partial = [&](double t, double h, int piece) {
    c.PartialStep(pieces[piece], t, h, &xi);
    ++st.steps;
  };
  auto reached = [&](int k) {
    traj->xi.col(k) = xi;
    return xi.allFinite();
  };
  WallClock clock(options.max_wall_time_s, 64);
  bool timed_out = false;
  auto stop = [&](int) { return timed_out = clock.Over(); };
  const int k = walk::WalkGrid(traj->t, dt, pieces, input.pieces().empty() ? 0 : input.PieceAt(0), stop, run,
                               partial, reached);
  if (timed_out) {
    clock.Stopped("exact", traj->t(k), options.horizon_s, &st);
    traj->xi.rightCols(K - k - 1).setConstant(NAN);
  } else if (k + 1 < K || !traj->xi.col(K - 1).allFinite()) {
    // Overflow: report the first grid time whose state is not finite, NaN from there on.
    int bad = 1;
    while (bad < K && traj->xi.col(bad).allFinite()) ++bad;
    st.ok = false;
    st.failed_at_s = traj->t(std::min(bad, K - 1));
    st.message = "the state overflowed (unstable loop)";
    traj->xi.rightCols(K - bad).setConstant(NAN);
  }
  FillInput(input, traj);
  FillOutputs(model, traj);
  return st;
}

SimulationStatus ExactSimulator::SimulateRows(const LoopModel& model, const road::Signal& input,
                                              const SimulationOptions& options, const OutputSelection& sel,
                                              Trajectory* traj) {
  Cache& c = *cache_;
  SimulationStatus st;
  st.engine = "exact";
  const int N = model.num_states(), m = model.num_inputs();
  const bool control = sel.control || model.saturates();
  const int ry = static_cast<int>(sel.rows.size()), ru = control ? m : 0;
  model.Linear(&c.Acl, &c.bcl, nullptr, nullptr);
  c.Key();
  // Selected rows of the linear loop: Y_R = (C0 + Du Cu)_R xi + (d0 + Du du)_R s + d1_R s',
  // U = Cu xi + du s (unclamped: the caller checks the limit).
  c.Hx.resize(ry + ru, N + 1);
  c.d1_rows.resize(ry);
  for (int i = 0; i < ry; ++i) {
    const int row = sel.rows[i];
    c.Hx.row(i).head(N) = model.C0.row(row) + model.Du.row(row) * model.Cu;
    c.Hx(i, N) = model.d0(row) + model.Du.row(row).dot(model.du);
    c.d1_rows(i) = model.d1(row);
  }
  if (control) {
    c.Hx.bottomLeftCorner(m, N) = model.Cu;
    c.Hx.bottomRightCorner(m, 1) = model.du;
  }
  // The grid is kept when the trajectory already holds it (a tuner's repeated calls).
  {
    const long Kg = OutputGridSize(options.horizon_s, options.output_step_s) - 1;
    const bool same = traj->t.size() == Kg + 1 && traj->t(Kg) == std::min(Kg * options.output_step_s, options.horizon_s) &&
                      (Kg == 0 || traj->t(1) == std::min(options.output_step_s, options.horizon_s));
    if (!same) OutputGrid(options.horizon_s, options.output_step_s, &traj->t);
  }
  const int K = traj->num_samples();
  traj->rows = sel.rows;
  traj->xi.resize(0, 0);
  traj->Y.resize(ry, K);
  traj->U.resize(ru, K);
  const auto& pieces = walk::PiecesOrZero(input);
  const double dt = options.output_step_s;
  Eigen::VectorXd& xi = c.xcur;
  xi.setZero(N);

  // Sample k from the state at t_k, with s from the piece that holds t_k (as FillInput); k
  // never decreases, so `hold` walks the pieces once.
  int hold = 0;
  auto sample = [&](int k) {
    const double t = traj->t(k);
    double s = 0;
    if (!input.pieces().empty() && t >= 0) {
      hold = PieceHolding(pieces, t, hold);
      s = road::PieceValue(pieces[hold], t);
    }
    // Plain loops: at these sizes Eigen's dynamic products cost more in dispatch than in flops.
    const Eigen::Index hr = c.Hx.rows();
    const double* H = c.Hx.data();
    const double* x = xi.data();
    double* y = traj->Y.data() + static_cast<Eigen::Index>(k) * ry;
    double* u = traj->U.data() + static_cast<Eigen::Index>(k) * ru;
    for (int i = 0; i < ry + ru; ++i) {
      double acc = H[N * hr + i] * s;
      for (int j = 0; j < N; ++j) acc += H[j * hr + i] * x[j];
      (i < ry ? y[i] : u[i - ry]) = acc;
    }
  };

  auto partial = [&](double t, double h, int piece) {
    c.PartialStep(pieces[piece], t, h, &xi);
    ++st.steps;
  };

  // L full grid steps from sample k (state xi at t_k) inside piece `piece`: samples k+1..k+L
  // from one product per output kind; xi ends at t_{k+L}.
  bool finite = true;
  // The grid step exponential of a polynomial piece (short runs, sampled roads).
  auto ensure_step = [&]() {
    if (c.step_h != dt) {
      c.Compute(dt, false, 0.0, false, &c.step);
      c.step_h = dt;
    }
  };
  // One grid step from sample k inside polynomial piece p: xi+ = T [xi; p(t_k); c1], plain loops
  // (at these sizes Eigen's dynamic products cost more in dispatch than in flops).
  auto step_once = [&](const road::SignalPiece& p, int k) {
    const double* T = c.step.T.data();
    const double pv = p.c0 + p.c1 * (traj->t(k) - p.start_s);
    c.next.resize(N);
    const double* x = xi.data();
    double* xn = c.next.data();
    for (int i = 0; i < N; ++i) {
      double acc = T[N * N + i] * pv + T[(N + 1) * N + i] * p.c1;
      for (int m2 = 0; m2 < N; ++m2) acc += T[m2 * N + i] * x[m2];
      xn[i] = acc;
    }
    xi.swap(c.next);
  };
  auto steps = [&](int k, int L, int piece) {
    const road::SignalPiece& p = pieces[piece];
    const bool sinusoid = p.amplitude != 0;
    if (!sinusoid && L < kShortRun) {
      // A short run of a polynomial piece (a sampled profile has a knot at every sample): step
      // by step with one exponential, xi+ = T [xi; p; c1], plain loops.
      ensure_step();
      for (int j = 0; j < L; ++j) {
        step_once(p, k + j);
        sample(k + j + 1);
      }
      finite = xi.allFinite();
      st.steps += L;
      return;
    }
    Cache::RowEntry& e = c.RowFull(dt, sinusoid, sinusoid ? p.omega : 0.0, ry);
    const int Na = static_cast<int>(e.TB.cols());
    const int nblocks = (L + kRowBlock - 1) / kRowBlock;
    c.starts.resize(Na, nblocks);
    // Each block start from the previous one, written in place: xi rows by E^B, then the input's.
    for (int b = 0; b < nblocks; ++b) {
      double* col = c.starts.data() + static_cast<Eigen::Index>(b) * Na;
      if (b > 0) kernels::MatVec(e.TB, col - Na, col);
      else std::copy(xi.data(), xi.data() + N, col);
      walk::AugmentInput(p, traj->t(k + b * kRowBlock), sinusoid, N, col);
    }
    const int full = L / kRowBlock, rest = L - full * kRowBlock;
    if (full > 0) {
      if (ry > 0) {
        Eigen::Map<Eigen::MatrixXd> X(traj->Y.data() + static_cast<Eigen::Index>(k + 1) * ry,
                                      static_cast<Eigen::Index>(kRowBlock) * ry, full);
        kernels::Product(e.Ry, c.starts.leftCols(full), X);
      }
      if (ru > 0) {
        Eigen::Map<Eigen::MatrixXd> X(traj->U.data() + static_cast<Eigen::Index>(k + 1) * ru,
                                      static_cast<Eigen::Index>(kRowBlock) * ru, full);
        kernels::Product(e.Ru, c.starts.leftCols(full), X);
      }
    }
    if (rest > 0) {
      const Eigen::Index k0 = static_cast<Eigen::Index>(k + 1) + static_cast<Eigen::Index>(full) * kRowBlock;
      if (ry > 0) {
        Eigen::Map<Eigen::VectorXd> x(traj->Y.data() + k0 * ry, static_cast<Eigen::Index>(rest) * ry);
        kernels::MatVec(e.Ry.topRows(static_cast<Eigen::Index>(rest) * ry), c.starts.col(full).data(), x.data());
      }
      if (ru > 0) {
        Eigen::Map<Eigen::VectorXd> x(traj->U.data() + k0 * ru, static_cast<Eigen::Index>(rest) * ru);
        kernels::MatVec(e.Ru.topRows(static_cast<Eigen::Index>(rest) * ru), c.starts.col(full).data(), x.data());
      }
    }
    // The state at t_{k+L}.
    const Eigen::MatrixXd& T = rest > 0 ? Cache::Tail(&e, rest, N) : e.TB;
    c.next.resize(N);
    kernels::MatVec(T, c.starts.col(rest > 0 ? full : full - 1).data(), c.next.data());
    xi.swap(c.next);
    finite = kernels::FindExtrema(c.starts.data(), c.starts.size()).finite && xi.allFinite();
    st.steps += L;
  };

  // A run that ends on a breakpoint takes s there from the next piece: sample k + L again
  // from xi after the run.
  auto run = [&](int k, int L, int piece) {
    steps(k, L, piece);
    if (finite) sample(k + L);
    return finite;
  };
  auto reached = [&](int k) {
    finite = xi.allFinite();
    sample(k);
    return finite;
  };
  // A sampled road (Cache::Sampled): the n pieces of one grid step each from sample k, in
  // blocks; samples k+1 .. k+n, xi ends at t_{k+n}.
  const int P = static_cast<int>(pieces.size());
  const double eps = 1e-9 * dt;
  auto stretch = [&](int k, int piece, bool* go_on) -> int {
    if (P - piece <= kMinStretch) return 0;
    constexpr int B = kSampledBlock;
    // The stretch's steps, and their inputs [p(t_j); c1] (step j at 2 j) in the same pass over
    // the pieces; padded with zeros to whole blocks below.
    const int most = std::min(K - 1 - k, P - 1 - piece);
    if (static_cast<int>(c.sUbuf.size()) < 2 * (most + B)) c.sUbuf.resize(2 * (most + B));
    double* u = c.sUbuf.data();
    int n = 0;
    {
      const double* t = traj->t.data() + k;
      const road::SignalPiece* p = pieces.data() + piece;
      for (; n < most; ++n) {
        if (p[n].amplitude != 0 || std::abs(t[n + 1] - t[n] - dt) > eps || std::abs(p[n + 1].start_s - t[n + 1]) > eps)
          break;
        u[2 * n] = p[n].c0 + p[n].c1 * (t[n] - p[n].start_s);
        u[2 * n + 1] = p[n].c1;
      }
    }
    if (n < kMinStretch) return 0;
    ensure_step();
    const int r = ry + ru;
    Cache::Sampled& z = c.sampled;
    if (!z.valid || z.h != dt || z.Hx.rows() != c.Hx.rows() || z.Hx != c.Hx) {
      const Eigen::MatrixXd Phi = c.step.T.leftCols(N), Gm = c.step.T.middleCols(N, 2);
      const Eigen::MatrixXd Hxx = c.Hx.leftCols(N);
      z.O.resize(static_cast<Eigen::Index>(B) * r, N);
      std::vector<Eigen::MatrixXd> M(B);  // Hxx Phi^d Gm
      Eigen::MatrixXd Od = Hxx, On;
      for (int d = 0; d < B; ++d) {
        M[d].noalias() = Od * Gm;
        On.noalias() = Od * Phi;
        Od.swap(On);
        z.O.middleRows(static_cast<Eigen::Index>(d) * r, r) = Od;  // Hxx Phi^(d+1)
      }
      z.Tz.setZero(static_cast<Eigen::Index>(B) * r, 2 * B);
      for (int j = 1; j <= B; ++j)
        for (int i = 0; i < j; ++i) z.Tz.block(static_cast<Eigen::Index>(j - 1) * r, 2 * i, r, 2) = M[j - 1 - i];
      z.G.resize(N, 2 * B);
      Eigen::MatrixXd Pd = Gm, Pn;  // Phi^d Gm
      for (int d = 0; d < B; ++d) {
        z.G.middleCols(2 * (B - 1 - d), 2) = Pd;
        Pn.noalias() = Phi * Pd;
        Pd.swap(Pn);
      }
      z.PhiB = Eigen::MatrixXd::Identity(N, N);
      for (int d = 0; d < B; ++d) z.PhiB = (Phi * z.PhiB).eval();
      z.Hx = c.Hx;
      z.h = dt;
      z.valid = true;
    }
    // Inputs of every step, a column per block (zero beyond the stretch).
    const int nb = (n + B - 1) / B;
    std::fill(u + 2 * n, u + 2 * B * nb, 0.0);
    const Eigen::Map<const Eigen::MatrixXd> sU(u, 2 * B, nb);
    c.sGU.resize(N, nb);
    kernels::Product(z.G, sU, c.sGU);
    c.sX0.resize(N, nb);
    c.sX0.col(0) = xi;
    for (int b = 1; b < nb; ++b) {  // Phi^B xi0 + (G U)_b, the product first (as Eigen's A x + v)
      double* x = c.sX0.col(b).data();
      kernels::MatVec(z.PhiB, c.sX0.col(b - 1).data(), x);
      const double* gu = c.sGU.col(b - 1).data();
      for (int i = 0; i < N; ++i) x[i] += gu[i];
    }
    c.sY.resize(z.O.rows(), nb);
    kernels::Product(z.O, c.sX0, c.sY);
    kernels::ProductBlockLower(z.Tz, sU, c.sY, true, r, 2);  // Tz's blocks above the diagonal are 0
    // Sample k + j is held by piece + j (polynomial: s = c0 + c1 (t - start)); the stacked
    // samples are contiguous, r numbers each.
    // s at sample j < n is step j's p(t_j), already in u; at sample n from its own piece.
    {
      const double* hs = c.Hx.data() + static_cast<Eigen::Index>(N) * r;
      const double* col = c.sY.data();
      const road::SignalPiece& last = pieces[piece + n];
      const double s_last = last.c0 + last.c1 * (traj->t(k + n) - last.start_s);
      for (int i = 0; i < r; ++i) {
        const bool is_y = i < ry;
        const int rows = is_y ? ry : ru;
        double* out = (is_y ? traj->Y.data() + i : traj->U.data() + (i - ry)) + static_cast<Eigen::Index>(k) * rows;
        const double h = hs[i];
        const double* v = col + i;
        for (int j = 1; j < n; ++j)
          out[static_cast<Eigen::Index>(j) * rows] = v[static_cast<Eigen::Index>(j - 1) * r] + h * u[2 * j];
        out[static_cast<Eigen::Index>(n) * rows] = v[static_cast<Eigen::Index>(n - 1) * r] + h * s_last;
      }
    }
    hold = piece + n;
    // The state at t_{k+n}: from the last block's start, its remaining steps one by one.
    xi = c.sX0.col(nb - 1);
    for (int j = (nb - 1) * B; j < n; ++j) step_once(pieces[piece + j], k + j);
    finite = xi.allFinite() && kernels::FindExtrema(c.sY.data(), c.sY.size()).finite;
    st.steps += n;
    *go_on = finite;
    return n;
  };
  WallClock clock(options.max_wall_time_s, 64);
  bool timed_out = false;
  auto stop = [&](int) { return timed_out = clock.Over(); };
  sample(0);
  const int k = walk::WalkGridStretches(traj->t, dt, pieces, input.pieces().empty() ? 0 : input.PieceAt(0), stop,
                                        stretch, run, partial, reached);
  if (timed_out) {
    clock.Stopped("exact", traj->t(k), options.horizon_s, &st);
    if (ry > 0) traj->Y.rightCols(K - k - 1).setConstant(NAN);
    if (ru > 0) traj->U.rightCols(K - k - 1).setConstant(NAN);
    return st;
  }
  auto column_finite = [&](int j) {
    return (ry == 0 || traj->Y.col(j).allFinite()) && (ru == 0 || traj->U.col(j).allFinite());
  };
  if (!finite || !column_finite(K - 1)) {
    // Overflow: the first grid time whose samples are not finite (or the last one computed).
    int bad = 1;
    while (bad < std::min(k + 1, K) && column_finite(bad)) ++bad;
    bad = std::min(bad, K - 1);
    st.ok = false;
    st.failed_at_s = traj->t(bad);
    st.message = "the state overflowed (unstable loop)";
    if (ry > 0) traj->Y.rightCols(K - bad).setConstant(NAN);
    if (ru > 0) traj->U.rightCols(K - bad).setConstant(NAN);
    return st;
  }
  // The d1 s' term (outputs with feed-through of the input's rate).
  traj->s.resize(0);
  if (ry > 0 && !(c.d1_rows.array() == 0).all()) {
    FillDerivative(input, traj);
    for (int i = 0; i < ry; ++i)
      if (c.d1_rows(i) != 0) traj->Y.row(i) += c.d1_rows(i) * traj->ds.transpose();
  } else {
    traj->ds.resize(0);
  }
  return st;
}

}  // namespace gaintune::sim
