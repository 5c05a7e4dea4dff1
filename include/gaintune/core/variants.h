// Plant variants and uncertain parameters of a quarter-car problem: the problem of one variant
// (or one Monte Carlo sample) is the nominal problem with the plant rebuilt from other
// parameters; everything else (scenarios, controller structure, requirements, designs) is kept.
// The sampling is reproducible on any machine: std::mt19937_64 (its output is fixed by the C++
// standard) and gaintune's own transforms (the distributions of <random> are not portable).
#pragma once

#include <cstdint>
#include <string>
#include <utility>
#include <vector>

#include "gaintune/core/problem.h"
#include "gaintune/plant/quarter_car.h"

namespace gaintune {

double ParamValue(const plant::QuarterCarParams& p, QuarterCarParam which);
void SetParam(plant::QuarterCarParams& p, QuarterCarParam which, double value);

// The nominal parameters with the variant's overrides.
plant::QuarterCarParams ApplyVariant(const plant::QuarterCarParams& nominal, const PlantVariant& variant);

// The problem on other quarter-car parameters: plant and roles rebuilt, `variants` and
// `uncertainty` cleared and requirements over the nominal plant (a variant has no variants).
// Throws std::invalid_argument when the problem has no quarter-car plant or the parameters are
// invalid.
Problem ProblemWithParams(const Problem& nominal, const plant::QuarterCarParams& params);

// The nominal plant first ("nominal"), then the problem's variants in file order.
std::vector<std::pair<std::string, plant::QuarterCarParams>> VariantSet(const Problem& problem);

// `samples` draws of the uncertain parameters, each the nominal parameters with the uncertain
// ones replaced: draw i, parameter j uses the (i * P + j)-th output of mt19937_64(seed), P the
// number of uncertain parameters.
std::vector<plant::QuarterCarParams> SampleParams(const plant::QuarterCarParams& nominal,
                                                  const Uncertainty& uncertainty);

// The standard normal quantile Phi^-1(p), 0 < p < 1, to ~1 ulp of the double result (Acklam's
// rational approximation, then one Halley step on erfc).
double NormalQuantile(double p);
// Phi(x) = erfc(-x / sqrt 2) / 2.
double NormalCdf(double x);

// The value at quantile u in (0, 1) of the parameter's distribution (uniform: min + u (max -
// min); normal: the inverse CDF of the truncated normal).
double DistributionQuantile(const UncertainParameter& p, double u);

// Linear-interpolation percentile of the sorted sample (NumPy's default, Hyndman & Fan type 7):
// position (n - 1) q / 100. NaN when v is empty.
double Percentile(std::vector<double> v, double q);

// The Wilson score interval of k successes in n trials at normal quantile z (1.96: 95 %).
std::pair<double, double> WilsonInterval(long k, long n, double z = 1.959963984540054);

}  // namespace gaintune
