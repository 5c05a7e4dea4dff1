// Piecewise input signals, the one representation every scenario input is turned into:
//   s(t) = c0 + c1 (t - start) + amplitude sin(omega (t - start) + phase)   on [start, next start)
// and s(t) = 0 before the first piece. Jumps between pieces are allowed (ideal steps). Both
// simulation engines integrate exactly this function; the exact engine in closed form.
#pragma once

#include <optional>
#include <vector>

namespace gaintune::road {

struct SignalPiece {
  double start_s = 0;     // piece starts here (right-continuous)
  double c0 = 0;          // value of the polynomial part at start_s
  double c1 = 0;          // slope of the polynomial part [unit/s]
  double amplitude = 0;   // sinusoidal part
  double omega = 0;       // rad/s
  double phase = 0;       // rad
};

class Signal {
 public:
  Signal() = default;
  // Pieces must have strictly increasing, finite start times >= 0; a zero piece is inserted at
  // t = 0 when the first starts later. Throws std::invalid_argument otherwise.
  explicit Signal(std::vector<SignalPiece> pieces);

  const std::vector<SignalPiece>& pieces() const { return pieces_; }
  // Index of the piece in force at t (right-continuous).
  int PieceAt(double t) const;
  double Value(double t) const;       // right limit at a jump
  double Derivative(double t) const;  // of the smooth part; impulses at jumps are not included
  // Value the signal keeps for ever after its last piece, if that piece is constant.
  std::optional<double> FinalValue() const;
  // Largest |s(t)| (exact for each piece type), the amplitude that "peak / input" refers to.
  double MaxAbs() const;

 private:
  std::vector<SignalPiece> pieces_;
};

// s(t - delay): every piece starts delay_s later, and the signal is 0 before (the rear tyre of a
// half car on the front tyre's road). delay_s finite and >= 0.
Signal Delayed(const Signal& s, double delay_s);

double PieceValue(const SignalPiece& p, double t);
double PieceDerivative(const SignalPiece& p, double t);

}  // namespace gaintune::road
