// Every validation branch of the problem loader, by the message it must produce.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "gaintune/io/problem_file.h"
#include "test_util.h"

namespace gaintune::io {
namespace {

using ::testing::HasSubstr;
using Json = nlohmann::json;

Json Base() {
  return Json::parse(R"({
    "name": "t",
    "plant": {"type": "quarter_car", "params": {"sprung_mass_kg": 700, "unsprung_mass_kg": 90,
      "suspension_stiffness_N_per_m": 62000, "suspension_damping_Ns_per_m": 500,
      "tyre_stiffness_N_per_m": 570000, "tyre_damping_Ns_per_m": 22500}},
    "controller": {"integral_of": ["suspension_deflection"]},
    "scenarios": [{"name": "s", "input": {"type": "step", "amplitude": 0.25}}],
    "designs": [{"name": "d", "K": [[1, 2, 3, 4, 5]]}]})");
}

Json StateSpaceBase() {
  Json j = Base();
  j["plant"] = Json::parse(R"({"type": "state_space", "A": [[0, 1], [-4, -1]], "B": [[0], [1]],
                               "E": [[0], [4]], "C": [[1, 0]]})");
  j["controller"] = Json::object();
  j["designs"] = Json::parse(R"([{"name": "d", "K": [[1, 1]]}])");
  return j;
}

std::string ErrorOf(const Json& j) {
  try {
    ParseProblem(j.dump(), ".");
  } catch (const ProblemError& e) {
    return e.what();
  }
  return "(no error)";
}

TEST(ProblemFile, BaseProblemsAreValid) {
  EXPECT_EQ(ErrorOf(Base()), "(no error)");
  EXPECT_EQ(ErrorOf(StateSpaceBase()), "(no error)");
}

TEST(ProblemFile, MalformedJson) {
  try {
    ParseProblem("{\"name\": ", ".");
    FAIL();
  } catch (const ProblemError& e) {
    EXPECT_THAT(e.what(), HasSubstr("malformed JSON"));
  }
}

TEST(ProblemFile, UnknownKeysAreRejectedWithTheirPath) {
  Json j = Base();
  j["plant"]["params"]["spring"] = 1;
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/params/spring: unknown key"));
  j = Base();
  j["colour"] = "red";
  EXPECT_THAT(ErrorOf(j), HasSubstr("/colour: unknown key"));
}

TEST(ProblemFile, WrongTypes) {
  Json j = Base();
  j["plant"]["params"]["sprung_mass_kg"] = "700";
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/params/sprung_mass_kg = \"700\": must be a number, got a string"));
  j = Base();
  j["plant"]["params"]["sprung_mass_kg"] = "NaN";
  EXPECT_THAT(ErrorOf(j), HasSubstr("must be a number, got a string"));
}

TEST(ProblemFile, NonPositiveMassesAndStiffnesses) {
  Json j = Base();
  j["plant"]["params"]["sprung_mass_kg"] = -700;
  EXPECT_EQ(ErrorOf(j), "/plant/params/sprung_mass_kg = -700: must be > 0");
  j = Base();
  j["plant"]["params"]["tyre_stiffness_N_per_m"] = 0;
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/params/tyre_stiffness_N_per_m = 0: must be > 0"));
  j = Base();
  j["plant"]["params"]["suspension_damping_Ns_per_m"] = -1;
  EXPECT_THAT(ErrorOf(j), HasSubstr("suspension_damping_Ns_per_m = -1: must be >= 0"));
}

TEST(ProblemFile, HugeNumbers) {
  Json j = Base();
  j["designs"][0]["K"][0][0] = 1e300;
  EXPECT_THAT(ErrorOf(j), HasSubstr("/designs/0/K/0/0 = 1e+300: magnitude must be <= 1e+15"));
}

TEST(ProblemFile, MissingRequiredKey) {
  Json j = Base();
  j["plant"]["params"].erase("unsprung_mass_kg");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/params/unsprung_mass_kg: is required"));
}

TEST(ProblemFile, GainOfTheWrongSize) {
  Json j = Base();
  j["designs"][0]["K"] = Json::parse("[[1, 2, 3, 4]]");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/designs/0/K: is 1 x 4, must be 1 x 5"));
}

TEST(ProblemFile, NonSquareAndMismatchedStateSpace) {
  Json j = StateSpaceBase();
  j["plant"]["A"] = Json::parse("[[0, 1, 2], [-4, -1, 0]]");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/A: must be a non-empty square matrix, got 2 x 3"));
  j = StateSpaceBase();
  j["plant"]["B"] = Json::parse("[[0], [1], [2]]");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/B: is 3 x 1, must be 2 x k"));
  j = StateSpaceBase();
  j["plant"]["A"] = Json::parse("[[0, 1], [-4]]");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/A/1: has 1 entries, row 0 has 2"));
}

TEST(ProblemFile, UncontrollableUnstablePlantNamesTheMode) {
  Json j = StateSpaceBase();
  j["plant"]["A"] = Json::parse("[[0.5, 0], [0, -1]]");
  j["plant"]["B"] = Json::parse("[[0], [1]]");
  EXPECT_THAT(ErrorOf(j), HasSubstr("not stabilisable: mode(s) 0.5+0i cannot be moved"));
}

TEST(ProblemFile, UnstableButControllableOpenLoopIsAccepted) {
  Json j = StateSpaceBase();
  j["plant"]["A"] = Json::parse("[[0, 1], [4, 0]]");  // poles +-2
  EXPECT_EQ(ErrorOf(j), "(no error)");
}

TEST(ProblemFile, IntegralOfAnOutputTheActuatorCannotSteer) {
  // Integrating a constant-zero output adds a pole at 0 no gain can move.
  Json j = StateSpaceBase();
  j["plant"]["C"] = Json::parse("[[1, 0], [0, 0]]");
  j["controller"]["integral_of"] = Json::parse(R"(["y2"])");
  j["designs"][0]["K"] = Json::parse("[[1, 1, 1]]");
  EXPECT_THAT(ErrorOf(j), HasSubstr("not stabilisable"));
}

TEST(ProblemFile, UnknownNamesAndTypes) {
  Json j = Base();
  j["controller"]["integral_of"] = Json::parse(R"(["travel"])");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/controller/integral_of/0 = \"travel\": is not an output of the plant"));
  j = Base();
  j["plant"]["type"] = "full_car";
  EXPECT_THAT(ErrorOf(j), HasSubstr("/plant/type = \"full_car\": must be one of quarter_car, half_car, state_space"));
  j = Base();
  j["scenarios"][0]["input"]["type"] = "chirp";
  EXPECT_THAT(ErrorOf(j), HasSubstr("/scenarios/0/input/type = \"chirp\": must be one of"));
  j = Base();
  j["scenarios"][0]["channel"] = "wind";
  EXPECT_THAT(ErrorOf(j), HasSubstr("/scenarios/0/channel = \"wind\": must name a disturbance or an input"));
}

TEST(ProblemFile, DuplicateNames) {
  Json j = Base();
  j["designs"].push_back(j["designs"][0]);
  EXPECT_THAT(ErrorOf(j), HasSubstr("/designs/1/name = \"d\": is used by another design"));
}

TEST(ProblemFile, HorizonAndSampleLimits) {
  Json j = Base();
  j["scenarios"][0]["horizon_s"] = 1e6;
  EXPECT_THAT(ErrorOf(j), HasSubstr("/scenarios/0/horizon_s = 1000000.0: must be <= 3600"));
  j = Base();
  j["scenarios"][0]["horizon_s"] = 3000;
  j["scenarios"][0]["output_step_s"] = 1e-5;
  EXPECT_THAT(ErrorOf(j), HasSubstr("samples exceeds the limit"));
}

TEST(ProblemFile, InputParameterRules) {
  Json j = Base();
  j["scenarios"][0]["input"] = Json::parse(R"({"type": "ramp_step", "amplitude": 0.1, "rise_time_s": 0})");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/scenarios/0/input/rise_time_s = 0: must be > 0"));
  j = Base();
  j["scenarios"][0]["input"] = Json::parse(
      R"({"type": "pulses", "events": [{"start_s": 1, "duration_s": 1, "amplitude": 1}, {"start_s": 1.5, "duration_s": 1, "amplitude": 1}]})");
  EXPECT_THAT(ErrorOf(j), HasSubstr("no overlap"));
  j = Base();
  j["scenarios"][0]["input"] = Json::parse(R"({"type": "iso8608", "class": "Z", "speed_kmh": 10})");
  EXPECT_THAT(ErrorOf(j), HasSubstr("/scenarios/0/input/class = \"Z\": must be one of A, B"));
  j = Base();
  j["scenarios"][0]["input"] = Json::parse(R"({"type": "iso8608", "class": "C"})");
  EXPECT_THAT(ErrorOf(j), HasSubstr("give exactly one of speed_kmh and speed_m_per_s"));
}

TEST(ProblemFile, CsvRoadWithNonMonotonicTime) {
  const std::string dir = ::testing::TempDir();
  {
    std::ofstream f(dir + "/road.csv");
    f << "time_s,height_m\n0,0\n0.5,0.1\n0.4,0.2\n";
  }
  Json j = Base();
  j["scenarios"][0]["input"] = Json::parse(R"({"type": "csv", "file": "road.csv"})");
  try {
    ParseProblem(j.dump(), dir);
    FAIL();
  } catch (const ProblemError& e) {
    EXPECT_THAT(e.what(), HasSubstr("/scenarios/0/input/file"));
    EXPECT_THAT(e.what(), HasSubstr("line 4: time 0.4 s must be greater than the previous 0.5 s"));
  }
}

TEST(ProblemFile, CsvRoadIsInterpolated) {
  const std::string dir = ::testing::TempDir();
  {
    std::ofstream f(dir + "/road2.csv");
    f << "# profile\ntime_s,height_m\n0,0\n1,0.2\n2,0.2\n";
  }
  Json j = Base();
  j["scenarios"][0]["input"] = Json::parse(R"({"type": "csv", "file": "road2.csv"})");
  const Problem p = ParseProblem(j.dump(), dir);
  EXPECT_DOUBLE_EQ(p.scenarios[0].input.Value(0.5), 0.1);
  EXPECT_DOUBLE_EQ(p.scenarios[0].input.Value(1.5), 0.2);
  EXPECT_DOUBLE_EQ(p.scenarios[0].input.Value(7), 0.2);
}

TEST(ProblemFile, ShippedProblemsLoad) {
  for (const char* f : {"problems/kubota-m110x.json", "problems/kubota-m110x-robust.json", "problems/kubota-m110x-realistic.json",
                        "problems/kubota-m110x-half-car.json", "problems/ctms-bus.json"}) {
    const Problem p = testing::LoadProblem(f);
    EXPECT_FALSE(p.source_sha256.empty());
    EXPECT_EQ(p.source_sha256.size(), 64u);
  }
}

TEST(Sha256, KnownVectors) {
  // FIPS 180-4 examples.
  EXPECT_EQ(Sha256Hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
  EXPECT_EQ(Sha256Hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(Sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
            "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1");
}

}  // namespace
}  // namespace gaintune::io
