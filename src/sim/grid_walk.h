// The exact engine's walk over the output grid and the pieces of an input, shared by the exact
// engine (both its paths) and the Ipopt sensitivities (src/tune/smooth_objective.cc), so that
// the three propagate over the same steps: runs of full grid steps inside one piece, and grid
// steps that cross breakpoints made of partial steps, one per piece they touch.
#pragma once

#include <algorithm>
#include <cmath>
#include <vector>

#include <Eigen/Dense>

#include "gaintune/road/signal.h"
#include "gaintune/sim/simulator.h"

namespace gaintune::sim::walk {

// The signal of an input without pieces: zero from t = 0.
inline const std::vector<road::SignalPiece>& PiecesOrZero(const road::Signal& input) {
  static const std::vector<road::SignalPiece> zero(1);
  return input.pieces().empty() ? zero : input.pieces();
}

// w = [xi; p; c1; a sin(theta); a cos(theta)] at time t of piece p (InputGeneratorStep's state).
// The input generator's entries w[N..] of the augmented state at time t (w[0..N) is xi).
inline void AugmentInput(const road::SignalPiece& p, double t, bool sinusoid, int N, double* w) {
  const double tau = t - p.start_s;
  w[N] = p.c0 + p.c1 * tau;
  w[N + 1] = p.c1;
  if (sinusoid) {
    const double th = p.omega * tau + p.phase;
    w[N + 2] = p.amplitude * std::sin(th);
    w[N + 3] = p.amplitude * std::cos(th);
  }
}

inline void Augment(const road::SignalPiece& p, double t, bool sinusoid, const Eigen::Ref<const Eigen::VectorXd>& xi,
                    Eigen::VectorXd* w) {
  const int N = static_cast<int>(xi.size());
  w->resize(AugmentedInputSize(N, sinusoid));
  w->head(N) = xi;
  AugmentInput(p, t, sinusoid, N, w->data());
}

// Full grid steps [t_j, t_j+1] from sample k that end at or before brk (to within eps), on the
// uniform grid of OutputGrid (every step full but perhaps the last): a few comparisons instead
// of a scan of the grid.
inline int FullSteps(const Eigen::VectorXd& t, int k, double dt, double eps, double brk) {
  const int K = static_cast<int>(t.size());
  if (brk < t(k) + 16 * dt) {
    // A near breakpoint (a sampled profile has one at every sample): the short scan is cheaper.
    int L = 0;
    while (k + L + 1 < K && std::abs(t(k + L + 1) - t(k + L) - dt) <= eps && t(k + L + 1) <= brk + eps) ++L;
    return L;
  }
  int j = K - 1;  // last sample reached by full steps
  if (j > k && std::abs(t(j) - t(j - 1) - dt) > eps) --j;
  if (brk < INFINITY) {
    const double jb = std::floor((brk + eps) / dt);
    if (jb < j) j = std::max(k, static_cast<int>(jb));
    while (j < K - 1 && t(j + 1) <= brk + eps && std::abs(t(j + 1) - t(j) - dt) <= eps) ++j;
    while (j > k && t(j) > brk + eps) --j;
  }
  return std::max(0, j - k);
}

// The walk from sample 0 to the last sample of the grid t (OutputGrid(horizon, dt)) over the
// pieces (PiecesOrZero), starting in piece `piece` (Signal::PieceAt(0)). A breakpoint within
// eps = 1e-9 dt of a grid point is on it. The callers hold the propagated state:
//   bool stop(int k)                       checked before each step from sample k (a wall clock)
//   bool run(int k, int L, int piece)      L >= 1 full steps of dt from sample k inside `piece`;
//                                          false stops the walk (a state not finite)
//   void partial(double t, double h, int piece)   one step of length h from t inside `piece`
//   bool reached(int k)                    sample k reached by partial steps; false stops
// Returns the last sample reached (K - 1 unless stopped).
// With `stretch` as well:
//   int stretch(int k, int piece, bool* go_on)   the n >= 0 grid steps from sample k it took at
//                                          once, over pieces piece .. piece + n - 1 (a sampled
//                                          road: one piece per grid step, piece + j holding
//                                          sample k + j); sample k + n is then in piece + n.
//                                          0 leaves them to run; *go_on = false stops the walk.
template <typename Stop, typename Stretch, typename Run, typename Partial, typename Reached>
int WalkGridStretches(const Eigen::VectorXd& t, double dt, const std::vector<road::SignalPiece>& pieces, int piece,
                      Stop&& stop, Stretch&& stretch, Run&& run, Partial&& partial, Reached&& reached) {
  const int K = static_cast<int>(t.size());
  const int P = static_cast<int>(pieces.size());
  const double eps = 1e-9 * dt;
  int k = 0;
  while (k + 1 < K) {
    if (stop(k)) return k;
    const double brk0 = piece + 1 < P ? pieces[piece + 1].start_s : INFINITY;
    if (brk0 <= t(k) + eps) { ++piece; continue; }
    if (brk0 < t(k) + 1.5 * dt) {
      bool go_on = true;
      const int n = stretch(k, piece, &go_on);
      if (n > 0) {
        k += n;
        piece += n;
        if (!go_on) return k;
        continue;
      }
    }
    const int L = FullSteps(t, k, dt, eps, brk0);
    if (L > 0) {
      const bool go_on = run(k, L, piece);
      k += L;
      if (!go_on) return k;
      continue;
    }
    // The step k -> k+1 is partial (the last step to the horizon) or crosses breakpoints.
    double at = t(k);
    const double t_next = t(k + 1);
    while (true) {
      const double brk = piece + 1 < P ? pieces[piece + 1].start_s : INFINITY;
      if (brk <= at + eps) { ++piece; continue; }
      if (brk < t_next - eps) {
        partial(at, brk - at, piece);
        at = brk;
        ++piece;
        continue;
      }
      partial(at, t_next - at, piece);
      break;
    }
    ++k;
    if (!reached(k)) return k;
  }
  return k;
}

template <typename Stop, typename Run, typename Partial, typename Reached>
int WalkGrid(const Eigen::VectorXd& t, double dt, const std::vector<road::SignalPiece>& pieces, int piece,
             Stop&& stop, Run&& run, Partial&& partial, Reached&& reached) {
  return WalkGridStretches(t, dt, pieces, piece, stop, [](int, int, bool*) { return 0; }, run, partial, reached);
}

}  // namespace gaintune::sim::walk
