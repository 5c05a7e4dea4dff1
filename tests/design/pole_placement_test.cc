// Pole placement against closed forms, a 50-digit Ackermann reference (SISO, where K is unique)
// and scipy.signal.place_poles (MIMO, where K is not unique: poles and conditioning compared).
// References: tests/data/lqr_reference.py -> lqr_reference.json.
#include "test_util.h"
#include "gaintune/design/pole_placement.h"
#include "gaintune/core/dense.h"

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

namespace gaintune::design {
namespace {

using ::testing::HasSubstr;
using Eigen::MatrixXd;
using Eigen::VectorXcd;

// The requirement: achieved poles within 1e-8 relative of the requested ones.
constexpr double kPlacementTol = 1e-8;
// SISO K is unique; on the paper plant the closed-loop eigenvector condition is ~1.7e3 (scipy),
// so K is determined to about 1e3 * eps relative.
constexpr double kSisoGainTol = 1e-11;
// MIMO robustness: our KNV method 0 may converge to a different local optimum than scipy's
// Tits-Yang; require the eigenvector condition within this factor of scipy's.
constexpr double kConditionFactorVsScipy = 1.5;
// Small integer closed forms.
constexpr double kClosedFormTol = 1e-13;

const nlohmann::json& Reference() {
  static const nlohmann::json ref = gaintune::testing::ReadJson("tests/data/lqr_reference.json");
  return ref;
}

MatrixXd Mat(const nlohmann::json& j) {
  MatrixXd M(j.size(), j[0].size());
  for (Eigen::Index i = 0; i < M.rows(); ++i) {
    for (Eigen::Index k = 0; k < M.cols(); ++k) M(i, k) = j[i][k].get<double>();
  }
  return M;
}

VectorXcd Poles(const nlohmann::json& j) {
  VectorXcd p(j.size());
  for (Eigen::Index i = 0; i < p.size(); ++i) p(i) = {j[i][0].get<double>(), j[i][1].get<double>()};
  return p;
}

// Independent check of the returned achieved poles: eigenvalues of A - B K recomputed here.
double PlacementError(const MatrixXd& A, const MatrixXd& B, const MatrixXd& K, const VectorXcd& want) {
  const VectorXcd got = Eigenvalues(A - B * K);
  double worst = 0;
  for (Eigen::Index i = 0; i < want.size(); ++i) {
    double best = 1e300;
    for (Eigen::Index j = 0; j < got.size(); ++j) best = std::min(best, std::abs(got(j) - want(i)));
    worst = std::max(worst, best / std::max(std::abs(want(i)), 1e-300));
  }
  return worst;
}

template <typename F>
std::string MessageOf(F f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "(no exception)";
}

TEST(PlacePoles, DoubleIntegratorClosedForm) {
  MatrixXd A(2, 2), B(2, 1);
  A << 0, 1, 0, 0;
  B << 0, 1;
  VectorXcd p(2);
  p << -1.0, -2.0;
  const PlacementResult r = PlacePoles(A, B, p);
  // s^2 + K2 s + K1 = (s + 1)(s + 2).
  EXPECT_NEAR(r.K(0, 0), 2.0, kClosedFormTol);
  EXPECT_NEAR(r.K(0, 1), 3.0, kClosedFormTol);
  EXPECT_LT(r.relative_placement_error, kPlacementTol);
  EXPECT_THAT(r.method, HasSubstr("SISO"));
}

TEST(PlacePoles, SisoPaperPlantMatchesHighPrecisionAckermann) {
  const auto& e = Reference()["place"]["paper_plant_siso"];
  const MatrixXd A = Mat(e["A"]), B = Mat(e["B"]), K = Mat(e["K"]);
  const VectorXcd p = Poles(e["poles"]);
  const PlacementResult r = PlacePoles(A, B, p);
  const double k_err = (r.K - K).norm() / K.norm();
  const double scipy_err = e["scipy_K_relative_error"].get<double>();
  std::printf("[ measured ] SISO paper plant: K err %.2e (scipy %.2e), placement %.2e, cond(V) %.3g "
              "(balanced %.3g, scipy %.3g)\n",
              k_err, scipy_err, r.relative_placement_error, r.eigenvector_condition,
              r.eigenvector_condition_balanced, e["scipy_eigenvector_condition"].get<double>());
  EXPECT_LT(k_err, kSisoGainTol);
  EXPECT_LT(r.relative_placement_error, kPlacementTol);
  EXPECT_LT(PlacementError(A, B, r.K, p), kPlacementTol);
}

void CheckMimo(const char* name) {
  SCOPED_TRACE(name);
  const auto& e = Reference()["place"][name];
  const MatrixXd A = Mat(e["A"]), B = Mat(e["B"]);
  const VectorXcd p = Poles(e["poles"]);
  const PlacementResult r = PlacePoles(A, B, p);
  const double scipy_cond = e["scipy_YT_eigenvector_condition"].get<double>();
  std::printf("[ measured ] %s: placement %.2e, cond(V) %.4g (scipy YT %.4g), %d sweeps\n", name,
              r.relative_placement_error, r.eigenvector_condition, scipy_cond, r.sweeps);
  EXPECT_LT(r.relative_placement_error, kPlacementTol);
  EXPECT_LT(PlacementError(A, B, r.K, p), kPlacementTol);
  EXPECT_LT(r.eigenvector_condition, kConditionFactorVsScipy * scipy_cond);
  EXPECT_THAT(r.method, HasSubstr("KNV"));
}

TEST(PlacePoles, MimoScipyDocumentationExample) { CheckMimo("scipy_doc_mimo"); }
TEST(PlacePoles, MimoRepeatedRealPoles) { CheckMimo("scipy_doc_mimo_repeated"); }
TEST(PlacePoles, MimoRepeatedComplexPair) { CheckMimo("scipy_doc_mimo_repeated_complex"); }

TEST(PlacePoles, UncontrollableModeMayStayWhereItIs) {
  MatrixXd A(2, 2), B(2, 1);
  A << -1, 0, 0, 2;
  B << 0, 1;
  VectorXcd p(2);
  p << -1.0, -3.0;
  const PlacementResult r = PlacePoles(A, B, p);
  EXPECT_LT(r.relative_placement_error, kPlacementTol);
  EXPECT_NEAR(r.K(0, 1), 5.0, kClosedFormTol);
}

TEST(PlacePolesDiagnostics, ComplexPoleWithoutConjugate) {
  VectorXcd p(2);
  p << std::complex<double>(1, 2), -1.0;
  EXPECT_EQ(MessageOf([&] { PlacePoles(MatrixXd::Zero(2, 2), MatrixXd::Identity(2, 2), p); }),
            "PlacePoles: complex pole 1+2i given without its conjugate");
}

// A single input with repeated poles (issue 19): the gain is unique; exact rational Ackermann on
// the stored data (tests/data/place_repeated_reference.py -> place_repeated_reference.json).
void CheckSingleInputRepeated(const char* name, double gain_tol) {
  const nlohmann::json ref = testing::ReadJson("tests/data/place_repeated_reference.json").at("cases").at(name);
  const MatrixXd A = testing::MatrixFromJson(ref.at("A")), B = testing::MatrixFromJson(ref.at("B"));
  const MatrixXd K_ref = testing::MatrixFromJson(ref.at("K"));
  VectorXcd p(A.rows());
  for (Eigen::Index i = 0; i < p.size(); ++i)
    p(i) = {ref.at("poles").at(i).at(0).get<double>(), ref.at("poles").at(i).at(1).get<double>()};
  const PlacementResult r = PlacePoles(A, B, p);
  const double k_err = (r.K - K_ref).norm() / K_ref.norm();
  std::printf("[ measured ] %s: K err %.2e, placement %.2e, cond(V) %.3g\n", name, k_err, r.relative_placement_error,
              r.eigenvector_condition);
  EXPECT_LT(k_err, gain_tol);
  EXPECT_THAT(r.method, HasSubstr("single-input Ackermann"));
  ASSERT_EQ(r.warnings.size(), 1u);
  EXPECT_THAT(r.warnings[0], HasSubstr("Jordan block"));
  EXPECT_GT(r.eigenvector_condition, 1e4);  // the computed eigenvectors of a Jordan block are nearly parallel
}

TEST(PlacePoles, SingleInputQuadruplePoleMatchesExactAckermann) { CheckSingleInputRepeated("integer_quadruple", 1e-13); }
TEST(PlacePoles, SingleInputDoublePairMatchesExactAckermann) {
  CheckSingleInputRepeated("paper_plant_double_pair", 1e-11);
}
TEST(PlacePoles, SingleInputTripleRealMatchesExactAckermann) {
  CheckSingleInputRepeated("paper_plant_triple_real", 1e-11);
}

// Through the problem file: the quadruple pole is placed, the warning reaches stderr and the
// design report, and K is the exact gain.
TEST(PlacePoles, ProblemFileWithARepeatedSingleInputPole) {
  namespace fs = std::filesystem;
  const nlohmann::json ref = testing::ReadJson("tests/data/place_repeated_reference.json").at("cases").at("integer_quadruple");
  nlohmann::json j = testing::TrackingProblem();
  j.erase("requirements");
  j["plant"] = {{"type", "state_space"}, {"A", ref.at("A")}, {"B", ref.at("B")},
                {"E", {{0.0}, {0.0}, {0.0}, {1.0}}}, {"C", {{1.0, 0.0, 0.0, 0.0}}},
                {"output_names", {"y"}}, {"disturbance_names", {"r"}}};
  j["simulation"]["horizon_s"] = 20;
  j["designs"] = {{{"name", "quad"}, {"method", "place"}, {"poles", ref.at("poles")}}};
  const fs::path dir = fs::path(::testing::TempDir()) / "gaintune_place_repeated";
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "p.json") << j.dump(2);
  const auto r = testing::RunCommand(std::string(GAINTUNE_CLI) + " simulate " + (dir / "p.json").string() +
                                     " --quiet --out " + (dir / "out").string());
  ASSERT_EQ(r.code, 0) << r.text;
  EXPECT_THAT(r.text, HasSubstr("warning: design quad: a pole repeated 4 times with a single input"));
  const nlohmann::json sim = testing::ReadJsonFile((dir / "out" / "simulation.json").string());
  const auto& d = sim.at("designs").at(0);
  ASSERT_EQ(d.at("name"), "quad");
  const MatrixXd K = testing::MatrixFromJson(d.at("K")), K_ref = testing::MatrixFromJson(ref.at("K"));
  EXPECT_LT((K - K_ref).norm(), 1e-13 * K_ref.norm()) << K;
  EXPECT_THAT(d.at("design_report").at("warnings").at(0).get<std::string>(), HasSubstr("4 x 4 Jordan block"));
}

TEST(PlacePolesDiagnostics, MultiplicityAboveRankB) {
  MatrixXd B = MatrixXd::Zero(3, 2);
  B(1, 0) = 1;
  B(2, 1) = 1;
  MatrixXd A(3, 3);
  A << 0, 1, 1, 0, 0, 0, 0, 0, 0;
  VectorXcd p = VectorXcd::Constant(3, -1.0);
  EXPECT_THAT(MessageOf([&] { PlacePoles(A, B, p); }),
              ::testing::StartsWith("PlacePoles: pole -1+0i repeated 3 times exceeds rank(B) = 2: with 2 independent "
                                    "inputs at most 2 closed-loop eigenvectors can share one eigenvalue"));
}

TEST(PlacePolesDiagnostics, InputsNegligibleAgainstAAreARuntimeErrorNotACrash) {
  // Found by fuzz/design_fuzz.cc (fuzz/design_corpus/place_degenerate_subspace): B is invertible,
  // but against the -4.7e12 entry of A its singular values (about 0.5) are below the rank
  // tolerance, so [A - p I, B] has numerical rank 2 < 3 inputs and the eigenvector subspace would
  // have more directions than states (an out-of-range block before the check).
  MatrixXd A(3, 3), B(3, 3);
  A << 2.7755575615628914e-15, 0, 3.5527136788005009e-15, 0, 0, -4741643894784.0, 0.015625, 0, 3.5625;
  B << 9.3132257461547852e-10, 0, -0.5, -0.5, -0.5, -0.5, -0.5, -8.8817841970012523e-16, 3.219646771412954e-15;
  EXPECT_THROW(PlacePoles(A, B, VectorXcd::Zero(3)), std::runtime_error);
}

TEST(PlacePolesDiagnostics, UncontrollableModeCannotMove) {
  MatrixXd A(2, 2), B(2, 1);
  A << -0.5, 0, 0, 2;
  B << 0, 1;
  VectorXcd p(2);
  p << -1.0, -2.0;
  EXPECT_EQ(MessageOf([&] { PlacePoles(A, B, p); }),
            "PlacePoles: mode -0.5+0i is uncontrollable and cannot be moved; asked -1+0i, -2+0i");
}

TEST(PlacePolesDiagnostics, WrongCountAndOptions) {
  VectorXcd p(1);
  p << -1.0;
  EXPECT_THAT(MessageOf([&] { PlacePoles(MatrixXd::Zero(2, 2), MatrixXd::Identity(2, 1), p); }),
              HasSubstr("PlacePoles: asked for 1 poles, the plant has 2 states"));
  PlacementOptions o;
  o.max_sweeps = -2;
  EXPECT_THAT(MessageOf([&] { o.Validate(); }), HasSubstr("PlacementOptions::max_sweeps = -2 must be >= 0"));
}

}  // namespace
}  // namespace gaintune::design
