#include "gaintune/road/signal.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace gaintune::road {

double PieceValue(const SignalPiece& p, double t) {
  const double tau = t - p.start_s;
  double v = p.c0 + p.c1 * tau;
  if (p.amplitude != 0) v += p.amplitude * std::sin(p.omega * tau + p.phase);
  return v;
}

double PieceDerivative(const SignalPiece& p, double t) {
  const double tau = t - p.start_s;
  double v = p.c1;
  if (p.amplitude != 0) v += p.amplitude * p.omega * std::cos(p.omega * tau + p.phase);
  return v;
}

Signal::Signal(std::vector<SignalPiece> pieces) : pieces_(std::move(pieces)) {
  for (size_t i = 0; i < pieces_.size(); ++i) {
    const auto& p = pieces_[i];
    if (!std::isfinite(p.start_s) || p.start_s < 0 || !std::isfinite(p.c0) || !std::isfinite(p.c1) ||
        !std::isfinite(p.amplitude) || !std::isfinite(p.omega) || !std::isfinite(p.phase))
      throw std::invalid_argument("Signal: piece " + std::to_string(i) +
                                  " has a non-finite or negative-time field");
    if (i > 0 && !(p.start_s > pieces_[i - 1].start_s))
      throw std::invalid_argument("Signal: piece " + std::to_string(i) + " starts at " +
                                  std::to_string(p.start_s) + " s, not after the previous piece");
  }
  if (pieces_.empty() || pieces_.front().start_s > 0) pieces_.insert(pieces_.begin(), SignalPiece{});
}

Signal Delayed(const Signal& s, double delay_s) {
  if (!(std::isfinite(delay_s) && delay_s >= 0))
    throw std::invalid_argument("Delayed: the delay must be finite and >= 0, got " + std::to_string(delay_s));
  std::vector<SignalPiece> pieces;
  for (const SignalPiece& p : s.pieces()) {
    const bool zero = p.c0 == 0 && p.c1 == 0 && p.amplitude == 0;
    if (pieces.empty() && zero) continue;  // the zero before the first piece is implied
    SignalPiece q = p;
    q.start_s = p.start_s + delay_s;
    // Two starts closer than the rounding of the shift: the later piece holds from there.
    if (!pieces.empty() && !(q.start_s > pieces.back().start_s)) pieces.pop_back();
    pieces.push_back(q);
  }
  return Signal(std::move(pieces));
}

int Signal::PieceAt(double t) const {
  auto it = std::upper_bound(pieces_.begin(), pieces_.end(), t,
                             [](double v, const SignalPiece& p) { return v < p.start_s; });
  if (it == pieces_.begin()) return 0;
  return static_cast<int>(it - pieces_.begin()) - 1;
}

double Signal::Value(double t) const {
  if (pieces_.empty() || t < 0) return 0;
  return PieceValue(pieces_[PieceAt(t)], t);
}

double Signal::Derivative(double t) const {
  if (pieces_.empty() || t < 0) return 0;
  return PieceDerivative(pieces_[PieceAt(t)], t);
}

std::optional<double> Signal::FinalValue() const {
  if (pieces_.empty()) return 0.0;
  const auto& p = pieces_.back();
  if (p.c1 != 0 || (p.amplitude != 0 && p.omega != 0)) return std::nullopt;
  return p.c0 + (p.omega == 0 ? p.amplitude * std::sin(p.phase) : 0.0);
}

double Signal::MaxAbs() const {
  double m = 0;
  for (size_t i = 0; i < pieces_.size(); ++i) {
    const auto& p = pieces_[i];
    const bool last = i + 1 == pieces_.size();
    const double end = last ? p.start_s : pieces_[i + 1].start_s;
    if (last) {
      // The last piece lasts for ever: a ramp is unbounded, a sinusoid reaches its crest.
      if (p.c1 != 0) return INFINITY;
      m = std::max(m, std::abs(p.c0) + std::abs(p.amplitude));
      continue;
    }
    // Sample densely plus the end points: exact for constants and ramps, and for sinusoids the
    // crest is found from the stationary points.
    m = std::max({m, std::abs(PieceValue(p, p.start_s)),
                  std::abs(p.c0 + p.c1 * (end - p.start_s) +
                           p.amplitude * std::sin(p.omega * (end - p.start_s) + p.phase))});
    if (p.amplitude != 0 && p.omega != 0) {
      if (p.c1 == 0) {
        // Crests where omega tau + phase = pi/2 + k pi inside the piece.
        const double kmin = std::ceil((p.phase - M_PI / 2) / M_PI - 1);
        for (double k = kmin;; ++k) {
          const double tau = (M_PI / 2 + k * M_PI - p.phase) / p.omega;
          if (tau > end - p.start_s) break;
          if (tau >= 0) m = std::max(m, std::abs(PieceValue(p, p.start_s + tau)));
          if (k - kmin > 1e6) break;
        }
      } else {
        const int n = 2000;
        for (int j = 1; j < n; ++j)
          m = std::max(m, std::abs(PieceValue(p, p.start_s + (end - p.start_s) * j / n)));
      }
    }
  }
  return m;
}

}  // namespace gaintune::road
