#include "gaintune/core/variants.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

namespace gaintune {
namespace {

double* ParamField(plant::QuarterCarParams& p, QuarterCarParam which) {
  switch (which) {
    case QuarterCarParam::kSprungMass: return &p.sprung_mass_kg;
    case QuarterCarParam::kUnsprungMass: return &p.unsprung_mass_kg;
    case QuarterCarParam::kSuspensionStiffness: return &p.suspension_stiffness_N_per_m;
    case QuarterCarParam::kSuspensionDamping: return &p.suspension_damping_Ns_per_m;
    case QuarterCarParam::kTyreStiffness: return &p.tyre_stiffness_N_per_m;
    case QuarterCarParam::kTyreDamping: return &p.tyre_damping_Ns_per_m;
    case QuarterCarParam::kGravity: return &p.gravity_m_per_s2;
  }
  throw std::logic_error("ParamField: unknown QuarterCarParam");
}

// A uniform draw in (0, 1): the top 53 bits of the generator's output, centred in their cell so
// that neither 0 nor 1 is ever returned.
double UnitDraw(std::mt19937_64& gen) {
  return (static_cast<double>(gen() >> 11) + 0.5) * 0x1.0p-53;
}

}  // namespace

double ParamValue(const plant::QuarterCarParams& p, QuarterCarParam which) {
  return *ParamField(const_cast<plant::QuarterCarParams&>(p), which);
}

void SetParam(plant::QuarterCarParams& p, QuarterCarParam which, double value) { *ParamField(p, which) = value; }

plant::QuarterCarParams ApplyVariant(const plant::QuarterCarParams& nominal, const PlantVariant& variant) {
  plant::QuarterCarParams p = nominal;
  for (const auto& [which, value] : variant.params) SetParam(p, which, value);
  return p;
}

Problem ProblemWithParams(const Problem& nominal, const plant::QuarterCarParams& params) {
  if (nominal.plant_type != PlantType::kQuarterCar || !nominal.quarter_car)
    throw std::invalid_argument("plant variants need a quarter_car plant");
  Problem p = nominal;
  p.quarter_car = params;
  p.plant = plant::QuarterCarModel(params);  // validates
  p.roles = plant::QuarterCarRoles(params, p.plant);
  p.variants.clear();
  p.uncertainty.reset();
  p.requirements.over_variants = VariantAggregate::kNominal;
  return p;
}

std::vector<std::pair<std::string, plant::QuarterCarParams>> VariantSet(const Problem& problem) {
  std::vector<std::pair<std::string, plant::QuarterCarParams>> out;
  if (!problem.quarter_car) return out;
  out.emplace_back("nominal", *problem.quarter_car);
  for (const auto& v : problem.variants) out.emplace_back(v.name, ApplyVariant(*problem.quarter_car, v));
  return out;
}

double NormalCdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

double NormalQuantile(double p) {
  if (!(p > 0.0 && p < 1.0)) {
    if (p == 0.0) return -INFINITY;
    if (p == 1.0) return INFINITY;
    return NAN;
  }
  // P. J. Acklam, "An algorithm for computing the inverse normal cumulative distribution
  // function" (2003): relative error below 1.15e-9 before refinement.
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02, -2.759285104469687e+02,
                             1.383577518672690e+02, -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00, 2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  constexpr double kLow = 0.02425;
  double x;
  if (p < kLow) {
    const double q = std::sqrt(-2 * std::log(p));
    x = (((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  } else if (p <= 1 - kLow) {
    const double q = p - 0.5, r = q * q;
    x = (((((a[0] * r + a[1]) * r + a[2]) * r + a[3]) * r + a[4]) * r + a[5]) * q /
        (((((b[0] * r + b[1]) * r + b[2]) * r + b[3]) * r + b[4]) * r + 1);
  } else {
    const double q = std::sqrt(-2 * std::log1p(-p));
    x = -(((((c[0] * q + c[1]) * q + c[2]) * q + c[3]) * q + c[4]) * q + c[5]) /
        ((((d[0] * q + d[1]) * q + d[2]) * q + d[3]) * q + 1);
  }
  // One Halley step on F(x) = Phi(x) - p (Acklam's refinement). Above the median F is computed
  // as (1 - p) - Q(x), Q(x) = erfc(x / sqrt 2) / 2 the upper tail (1 - p is exact there), so
  // neither tail cancels.
  const double e = p < 0.5 ? NormalCdf(x) - p : (1 - p) - 0.5 * std::erfc(x / std::sqrt(2.0));
  const double u = e * std::sqrt(2 * M_PI) * std::exp(x * x / 2);
  return x - u / (1 + x * u / 2);
}

double DistributionQuantile(const UncertainParameter& p, double u) {
  switch (p.distribution) {
    case Distribution::kUniform: return p.min + u * (p.max - p.min);
    case Distribution::kNormal: {
      const double lo = (p.min - p.mean) / p.std, hi = (p.max - p.mean) / p.std;
      // Sampled on the side of the mean where the truncation's CDF values are not near 1 (the
      // upper tail is the mirror image of the lower one), so a truncation far out keeps digits.
      if (lo > 0) {
        const double a = NormalCdf(-hi), b = NormalCdf(-lo);
        return p.mean - p.std * NormalQuantile(a + u * (b - a));
      }
      const double a = NormalCdf(lo), b = NormalCdf(hi);
      return p.mean + p.std * NormalQuantile(a + u * (b - a));
    }
  }
  return NAN;
}

std::vector<plant::QuarterCarParams> SampleParams(const plant::QuarterCarParams& nominal,
                                                  const Uncertainty& uncertainty) {
  std::mt19937_64 gen(uncertainty.seed);
  std::vector<plant::QuarterCarParams> out;
  out.reserve(static_cast<size_t>(std::max(uncertainty.samples, 0)));
  for (int i = 0; i < uncertainty.samples; ++i) {
    plant::QuarterCarParams p = nominal;
    for (const auto& up : uncertainty.parameters) SetParam(p, up.param, DistributionQuantile(up, UnitDraw(gen)));
    out.push_back(p);
  }
  return out;
}

double Percentile(std::vector<double> v, double q) {
  if (v.empty()) return NAN;
  std::sort(v.begin(), v.end());
  const double pos = (static_cast<double>(v.size()) - 1) * q / 100.0;
  const size_t i = static_cast<size_t>(std::floor(pos));
  if (i + 1 >= v.size()) return v.back();
  const double f = pos - static_cast<double>(i);
  return v[i] + f * (v[i + 1] - v[i]);
}

std::pair<double, double> WilsonInterval(long k, long n, double z) {
  if (n <= 0) return {0.0, 1.0};
  const double nn = static_cast<double>(n), kk = static_cast<double>(k), z2 = z * z;
  const double center = (kk + z2 / 2) / (nn + z2);
  const double half = z / (nn + z2) * std::sqrt(kk * (nn - kk) / nn + z2 / 4);
  return {std::max(0.0, center - half), std::min(1.0, center + half)};
}

}  // namespace gaintune
