// Plant variants, requirements over variants and the Monte Carlo robustness report, against
// SciPy (tests/data/robust_reference.py -> robust_reference.json): the paper's tractor with its
// gain K = [250 500 300 200 150], whose largest closed-loop pole modulus w decreases with the
// sprung mass M1 and with the tyre stiffness k2, so the share of samples with w below a
// threshold is a probability of the parameter's distribution, known exactly.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>
#include <string>

#include "gaintune/core/variants.h"
#include "gaintune/io/problem_file.h"
#include "gaintune/tune/objective.h"
#include "gaintune/tune/robustness.h"
#include "test_util.h"

namespace gaintune::tune {
namespace {

using Json = nlohmann::json;
using ::testing::HasSubstr;

const Json& Reference() {
  static const Json ref = gaintune::testing::ReadJson("tests/data/robust_reference.json");
  return ref;
}

// The paper's plant and gain, judged only by the largest pole modulus (no simulation).
Json PoleProblem(double w_max) {
  Json j = {
      {"name", "robust"},
      {"plant", gaintune::testing::PaperQuarterCarPlant()},
      {"controller", {{"integral_of", {"suspension_deflection"}}}},
      {"scenarios", Json::array()},
      {"requirements",
       {{"objective", {{{"metric", "max_natural_frequency_rad_s"}}}},
        {"constraints", {{{"metric", "max_natural_frequency_rad_s"}, {"max", w_max}}}}}},
      {"designs", {{{"name", "paper"}, {"method", "given"}, {"K", {{250, 500, 300, 200, 150}}}}}},
  };
  return j;
}

// Four standard deviations of a share estimated from n draws.
double ShareTolerance(double p, int n) { return 4 * std::sqrt(p * (1 - p) / n); }

TEST(Robustness, YieldOverUniformSprungMassIsTheExactProbability) {
  const Json& ref = Reference()["uniform_sprung_mass"]["max_natural_frequency_rad_s"];
  // w decreases with M1: w <= w(median) holds for M1 >= 1000 kg, probability 1/2.
  const double w50 = ref["quantiles_exact"]["0.5"].get<double>();
  Json j = PoleProblem(w50);
  const int n = 4000;
  j["uncertainty"] = {{"samples", n},
                      {"seed", 7},
                      {"parameters", {{{"name", "sprung_mass_kg"}, {"distribution", "uniform"}, {"min", 500}, {"max", 1500}}}}};
  const Problem p = io::ParseProblem(j.dump(), ".");
  const RobustnessReport r = MonteCarloReport(p, p.FindDesign("paper")->K, 2);
  EXPECT_EQ(r.samples, n);
  EXPECT_EQ(r.unstable, 0);
  EXPECT_NEAR(r.yield, 0.5, ShareTolerance(0.5, n));
  EXPECT_LE(r.yield_low, r.yield);
  EXPECT_GE(r.yield_high, r.yield);
  EXPECT_NEAR(r.constraint_hold_rate[0], r.yield, 1e-15);
  // Percentiles of w: the sampled quantile of M1 is within 4 sd of the exact one (sd of a
  // sample quantile of a uniform: 1000 sqrt(q (1 - q) / n) kg), mapped through w's slope
  // (at most 9.07e-5 per kg, from the reference).
  const double slope = 9.1e-5;
  for (const auto& [q, got] : {std::pair<double, double>{0.05, r.terms[0].p05}, {0.5, r.terms[0].p50}, {0.95, r.terms[0].p95}}) {
    // The 5th percentile of w is the 95th of the mass.
    const double tol = slope * 4 * 1000 * std::sqrt(q * (1 - q) / n);
    char key[32];  // "%g" of a double: at most 13 characters
    std::snprintf(key, sizeof key, "%g", q);
    EXPECT_NEAR(got, ref["quantiles_exact"][key].get<double>(), tol) << "q = " << q;
  }
  // The range of w over the samples lies inside w(1500) .. w(500).
  const Json& range = Reference()["uniform_sprung_mass"]["range"];
  EXPECT_GE(r.terms[0].min, range["w_at_1500"].get<double>() - 1e-9);
  EXPECT_LE(r.terms[0].max, range["w_at_500"].get<double>() + 1e-9);
  // The worst sample violates the bound most: the lightest body drawn (w largest), near 500 kg.
  ASSERT_EQ(r.worst_parameters.size(), 1u);
  EXPECT_LT(r.worst_parameters[0], 502.0);
  EXPECT_NEAR(r.worst_objective, r.terms[0].max, 1e-12);
  // Reproducible: the same seed gives the same report.
  const RobustnessReport again = MonteCarloReport(p, p.FindDesign("paper")->K, 1);
  EXPECT_EQ(again.feasible, r.feasible);
  EXPECT_EQ(again.terms[0].p50, r.terms[0].p50);
}

TEST(Robustness, TruncatedNormalTyreStiffnessSamplesAndYield) {
  const Json& ref = Reference()["truncated_normal_tyre_stiffness"];
  const double w0 = ref["max_natural_frequency_rad_s"]["w0"].get<double>();
  const double exact = ref["max_natural_frequency_rad_s"]["probability_w_le_w0_exact"].get<double>();
  Json j = PoleProblem(w0);
  const int n = 4000;
  j["uncertainty"] = {{"samples", n},
                      {"seed", 11},
                      {"parameters",
                       {{{"name", "tyre_stiffness_N_per_m"},
                         {"distribution", "normal"},
                         {"mean", 570000},
                         {"std", 60000},
                         {"min", 450000},
                         {"max", 650000}}}}};
  const Problem p = io::ParseProblem(j.dump(), ".");
  const auto draws = SampleParams(*p.quarter_car, *p.uncertainty);
  ASSERT_EQ(draws.size(), static_cast<size_t>(n));
  double sum = 0, sum2 = 0;
  for (const auto& d : draws) {
    ASSERT_GE(d.tyre_stiffness_N_per_m, 450000);
    ASSERT_LE(d.tyre_stiffness_N_per_m, 650000);
    EXPECT_EQ(d.sprung_mass_kg, 700);  // the others stay nominal
    sum += d.tyre_stiffness_N_per_m;
    sum2 += d.tyre_stiffness_N_per_m * d.tyre_stiffness_N_per_m;
  }
  const double mean = sum / n, sd = std::sqrt(sum2 / n - mean * mean);
  const double ref_mean = ref["truncnorm_mean"].get<double>(), ref_sd = ref["truncnorm_std"].get<double>();
  EXPECT_NEAR(mean, ref_mean, 4 * ref_sd / std::sqrt(n));
  EXPECT_NEAR(sd, ref_sd, 4 * ref_sd / std::sqrt(2.0 * n) * 1.5);  // sd of a sample sd, with kurtosis margin
  const RobustnessReport r = MonteCarloReport(p, p.FindDesign("paper")->K, 2);
  EXPECT_NEAR(r.yield, exact, ShareTolerance(exact, n));
}

TEST(Robustness, NormalQuantileWilsonAndPercentileMatchScipyNumpy) {
  for (const auto& pr : Reference()["norm_ppf"]) {
    const double p = pr[0].get<double>(), x = pr[1].get<double>();
    EXPECT_NEAR(NormalQuantile(p), x, 4e-16 * std::max(1.0, std::abs(x)) * 4) << "p = " << p;
  }
  for (const auto& c : Reference()["wilson_interval"]["cases"]) {
    const auto [lo, hi] = WilsonInterval(c["k"].get<long>(), c["n"].get<long>());
    EXPECT_NEAR(lo, std::max(0.0, c["lower"].get<double>()), 1e-15);
    EXPECT_NEAR(hi, std::min(1.0, c["upper"].get<double>()), 1e-15);
  }
  const std::vector<double> data = Reference()["percentile_type7"]["data"].get<std::vector<double>>();
  for (const auto& qv : Reference()["percentile_type7"]["values"])
    EXPECT_NEAR(Percentile(data, qv[0].get<double>()), qv[1].get<double>(), 1e-14);
}

// Variants of the paper's plant: the largest pole modulus of each is in the reference (nominal,
// M1 = 1500 kg, k2 = 450000 N/m).
Json VariantProblem(const std::string& over, double w_max) {
  Json j = PoleProblem(w_max);
  j["variants"] = {{{"name", "heavy_body"}, {"params", {{"sprung_mass_kg", 1500}}}},
                   {{"name", "soft_tyre"}, {"params", {{"tyre_stiffness_N_per_m", 450000}}}}};
  j["requirements"]["over_variants"] = over;
  return j;
}

TEST(Robustness, WorstAndMeanOverVariantsCombineEachVariantsValue) {
  const double w_nom = Reference()["uniform_sprung_mass"]["nominal"]["max_natural_frequency_rad_s"].get<double>();
  const double w_heavy = Reference()["uniform_sprung_mass"]["range"]["w_at_1500"].get<double>();
  const double w_soft = Reference()["truncated_normal_tyre_stiffness"]["w_at_450000"].get<double>();
  constexpr double kTol = 1e-11;  // double eigenvalues vs the accurate reference (8e-13 seen)
  {
    const Problem p = io::ParseProblem(VariantProblem("worst", 230).dump(), ".");
    Objective obj(p);
    ASSERT_EQ(obj.VariantNames(), (std::vector<std::string>{"nominal", "heavy_body", "soft_tyre"}));
    const CandidateValue v = obj.Evaluate(p.FindDesign("paper")->K);
    ASSERT_EQ(v.variants.size(), 3u);
    EXPECT_NEAR(v.variants[0].objective, w_nom, kTol);
    EXPECT_NEAR(v.variants[1].objective, w_heavy, kTol);
    EXPECT_NEAR(v.variants[2].objective, w_soft, kTol);
    EXPECT_NEAR(v.objective, w_soft, kTol);
    // 230 rad/s holds on the nominal and heavy plants, not on the soft tyre: infeasible, and the
    // constraint reports the soft tyre's value.
    EXPECT_TRUE(v.variants[0].feasible);
    EXPECT_TRUE(v.variants[1].feasible);
    EXPECT_FALSE(v.variants[2].feasible);
    EXPECT_FALSE(v.feasible);
    EXPECT_EQ(v.binding_variant, 2);
    EXPECT_NEAR(v.constraint_values[0], w_soft, kTol);
    EXPECT_NEAR(v.violations[0], (w_soft - 230) / 230, 1e-12);
  }
  {
    const Problem p = io::ParseProblem(VariantProblem("mean", 240).dump(), ".");
    Objective obj(p);
    const CandidateValue v = obj.Evaluate(p.FindDesign("paper")->K);
    EXPECT_NEAR(v.objective, (w_nom + w_heavy + w_soft) / 3, kTol);
    EXPECT_NEAR(v.term_values[0], (w_nom + w_heavy + w_soft) / 3, kTol);
    EXPECT_TRUE(v.feasible);
    EXPECT_EQ(v.binding_variant, -1);
  }
  {
    // Nominal: the variants are listed but the requirements read the nominal plant only.
    const Problem p = io::ParseProblem(VariantProblem("nominal", 240).dump(), ".");
    Objective obj(p);
    const CandidateValue v = obj.Evaluate(p.FindDesign("paper")->K);
    EXPECT_TRUE(v.variants.empty());
    EXPECT_NEAR(v.objective, w_nom, kTol);
  }
}

TEST(Robustness, ASampleThatCannotBeJudgedIsAFailedSampleNotACrash) {
  // A bound relative to the passive design's overshoot of the suspension deflection on a road
  // step, which is undefined (the deflection's final value is 0: MATLAB stepinfo's overshoot
  // relative to it does not exist): no sample can resolve the bound.
  Json j = PoleProblem(230);
  j["simulation"] = {{"horizon_s", 2}, {"output_step_s", 0.001}};
  j["scenarios"] = {{{"name", "step"}, {"channel", "road"}, {"input", {{"type", "step"}, {"amplitude", 0.1}}}}};
  j["designs"].push_back({{"name", "passive"}, {"K", {{0, 0, 0, 0, 0}}}});
  j["requirements"]["constraints"].push_back({{"metric", "overshoot_percent"}, {"scenario", "step"},
                                              {"output", "suspension_deflection"}, {"max", 0.5}, {"relative_to", "passive"}});
  j["uncertainty"] = {{"samples", 5}, {"parameters", {{{"name", "sprung_mass_kg"}, {"min", 600}, {"max", 800}}}}};
  const Problem p = io::ParseProblem(j.dump(), ".");
  const RobustnessReport r = MonteCarloReport(p, p.FindDesign("paper")->K, 2);
  EXPECT_EQ(r.samples, 5);
  EXPECT_EQ(r.failed, 5);
  EXPECT_EQ(r.unstable, 0);
  EXPECT_EQ(r.feasible, 0);
  EXPECT_EQ(r.yield, 0.0);
}

void ExpectRefused(const Json& j, const std::string& path, const std::string& rule) {
  try {
    io::ParseProblem(j.dump(), ".");
    ADD_FAILURE() << "accepted; expected " << path << ": " << rule;
  } catch (const io::ProblemError& e) {
    EXPECT_EQ(e.path(), path) << e.what();
    EXPECT_THAT(e.what(), HasSubstr(rule));
  }
}

TEST(Robustness, BadVariantsAndUncertaintyAreRefusedWithTheirPath) {
  Json j = VariantProblem("worst", 230);
  j["variants"][1]["params"] = {{"tyre_pressure_bar", 1.2}};
  ExpectRefused(j, "/variants/1/params", "unknown parameter \"tyre_pressure_bar\"");
  j = VariantProblem("worst", 230);
  j["variants"][0]["name"] = "nominal";
  ExpectRefused(j, "/variants/0/name", "implicit nominal");
  j = VariantProblem("worst", 230);
  j["variants"][0]["params"]["sprung_mass_kg"] = -5;
  ExpectRefused(j, "/variants/0/params", "sprung_mass_kg = -5 must be > 0");
  j = PoleProblem(230);
  j["requirements"]["over_variants"] = "worst";
  ExpectRefused(j, "/requirements/over_variants", "needs plant variants");
  j = VariantProblem("median", 230);
  ExpectRefused(j, "/requirements/over_variants", "must be one of nominal, worst, mean");
  j = PoleProblem(230);
  j["uncertainty"] = {{"parameters", {{{"name", "tyre_stiffness_N_per_m"}, {"distribution", "normal"}, {"mean", 1}, {"std", 1}}}}};
  ExpectRefused(j, "/uncertainty/parameters/0", "needs \"min\"");
  j["uncertainty"]["parameters"][0] = {{"name", "sprung_mass_kg"}, {"min", 0}, {"max", 100}};
  ExpectRefused(j, "/uncertainty/parameters/0/min", "must be > 0");
  j["uncertainty"]["parameters"][0] = {{"name", "sprung_mass_kg"}, {"min", 100}, {"max", 100}};
  ExpectRefused(j, "/uncertainty/parameters/0/max", "must be > min");
  j["uncertainty"]["parameters"][0] = {{"name", "sprung_mass_kg"}, {"min", 100}, {"max", 200}};
  j["uncertainty"]["samples"] = 0;
  ExpectRefused(j, "/uncertainty/samples", "must be an integer in [1, 100000]");
  j = VariantProblem("worst", 230);
  j["designs"].push_back({{"name", "ip"}, {"method", "tune"}, {"algorithm", "ipopt"}, {"start", "paper"}});
  ExpectRefused(j, "/designs/1/algorithm", "nominal plant only");
}

}  // namespace
}  // namespace gaintune::tune
