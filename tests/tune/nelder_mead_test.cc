// GT_NELDERMEAD and the peers' objective (bench/peers/peer_objective.json) against SciPy:
// tests/data/nelder_mead_reference.py runs scipy.optimize.minimize(method="Nelder-Mead") from the
// same simplex on the same objective (bench/peers/scipy_peer.py).
#include <gtest/gtest.h>

#include <cmath>

#include "gaintune/io/problem_file.h"
#include "gaintune/tune/objective.h"
#include "gaintune/tune/tuner.h"
#include "test_util.h"

namespace gaintune::tune {
namespace {

Eigen::MatrixXd Row(const nlohmann::json& v) {
  Eigen::MatrixXd K(1, static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) K(0, static_cast<Eigen::Index>(i)) = v[i].get<double>();
  return K;
}

TEST(PeerObjective, EqualsSciPysObjectiveAtGivenGains) {
  const Problem p = testing::LoadProblem("bench/peers/peer_objective.json");
  const auto ref = testing::ReadJson("tests/data/nelder_mead_reference.json");
  Objective obj(p);
  for (const char* name : {"paper", "scaled"}) {
    const double want = ref["objective_at"][name].get<double>();
    const CandidateValue v = obj.Evaluate(Row(ref["gains"][name]));
    ASSERT_TRUE(v.feasible) << name;
    EXPECT_NEAR(v.objective, want, 1e-9 * want) << name;
  }
}

TEST(PeerObjective, FixedPenaltyForUnstableAndUnsettledCandidates) {
  auto j = testing::ReadJson("bench/peers/peer_objective.json");
  j.erase("$schema");
  {
    const Problem p = io::ParseProblem(j.dump(), ".");
    Objective obj(p);
    Eigen::MatrixXd K(1, 5);
    K << 250, 500, 300, 200, -150;  // negative integral gain: a real pole in the right half plane
    const CandidateValue v = obj.Evaluate(K);
    EXPECT_FALSE(v.stable);
    EXPECT_EQ(v.objective, 1000.0);
  }
  // The paper K settles at 4.29 s: on a 2 s horizon it has not settled, which scores 1000 too.
  j["simulation"]["horizon_s"] = 2.0;
  const Problem p = io::ParseProblem(j.dump(), ".");
  Objective obj(p);
  Eigen::MatrixXd K(1, 5);
  K << 250, 500, 300, 200, 150;
  const CandidateValue v = obj.Evaluate(K);
  EXPECT_TRUE(v.stable);
  EXPECT_FALSE(v.feasible);
  EXPECT_EQ(v.objective, 1000.0);
  // Without fixed_penalty the graded penalty applies instead: more than the horizon.
  j["requirements"].erase("fixed_penalty");
  const Problem graded = io::ParseProblem(j.dump(), ".");
  Objective obj2(graded);
  const CandidateValue g = obj2.Evaluate(K);
  EXPECT_GT(g.objective, 2.0);
  EXPECT_NE(g.objective, 1000.0);
}

TEST(StandardNelderMead, FollowsSciPysRunOnThePeersObjective) {
  const Problem p = testing::LoadProblem("bench/peers/peer_objective.json");
  const auto ref = testing::ReadJson("tests/data/nelder_mead_reference.json")["nelder_mead"];
  const DesignSpec* d = p.FindDesign("nelder_mead_standard");
  ASSERT_NE(d, nullptr);
  ASSERT_EQ(d->tune->algorithm, "GT_NELDERMEAD");
  Objective obj(p);
  const TuneResult r = RunTuner(obj, *d->tune, p.FindDesign("paper")->K);
  ASSERT_TRUE(r.ok) << r.status;
  EXPECT_EQ(r.evaluations, ref["nfev"].get<long>());
  // Same algorithm, simplex and objective: the same minimum. The runs part by rounding late
  // (objective values agree to ~1e-12, enough to flip a near-tie), so to 1e-3 relative and the
  // gains to 2 %.
  const double best = ref["best"].get<double>();
  EXPECT_NEAR(r.value.objective, best, 1e-3 * best);
  const Eigen::MatrixXd Kref = Row(ref["K"]);
  for (Eigen::Index i = 0; i < Kref.size(); ++i)
    EXPECT_NEAR(r.K(0, i), Kref(0, i), 0.02 * Kref(0, i)) << "K entry " << i;
}

TEST(StandardNelderMead, SameRunTwiceIsBitIdentical) {
  auto j = testing::ReadJson("bench/peers/peer_objective.json");
  j.erase("$schema");
  for (auto& d : j["designs"])
    if (d["name"] == "nelder_mead_standard") d["max_evaluations"] = 300;
  const Problem p = io::ParseProblem(j.dump(), ".");
  const DesignSpec* d = p.FindDesign("nelder_mead_standard");
  Objective a(p), b(p);
  const TuneResult ra = RunTuner(a, *d->tune, p.FindDesign("paper")->K);
  const TuneResult rb = RunTuner(b, *d->tune, p.FindDesign("paper")->K);
  EXPECT_EQ(ra.evaluations, 300);
  EXPECT_EQ(ra.value.objective, rb.value.objective);
  for (Eigen::Index i = 0; i < ra.K.size(); ++i) EXPECT_EQ(ra.K.data()[i], rb.K.data()[i]);
}

}  // namespace
}  // namespace gaintune::tune
