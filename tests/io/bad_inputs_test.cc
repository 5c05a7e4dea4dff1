// The corpus of broken problem files (tests/bad_inputs/, see its README): every file is run through
// the command line as a user runs it, `gaintune validate FILE` and `gaintune simulate FILE --out
// DIR`, and must give the exit code and message of tests/bad_inputs/expected.json, and write
// nothing when it is rejected.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <set>
#include <string>
#include <vector>

#include "test_util.h"

namespace gaintune {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;
using Json = nlohmann::json;

const char* const kCorpus = "tests/bad_inputs";

struct CliResult {
  int code;
  std::string output;  // stdout and stderr
};

CliResult Cli(const std::string& args) {
  const std::string cmd = std::string(GAINTUNE_CLI) + " " + args + " 2>&1";
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {-1, "popen failed"};
  std::string out;
  char buf[512];
  while (fgets(buf, sizeof buf, p)) out += buf;
  const int status = pclose(p);
  return {WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status), out};
}

std::string Quote(const fs::path& p) { return "'" + p.string() + "'"; }

Json Expectations() { return testing::ReadJson(std::string(kCorpus) + "/expected.json"); }

// The message field: one substring or a list of substrings that must all appear.
std::vector<std::string> Substrings(const Json& m) {
  if (m.is_string()) return {m.get<std::string>()};
  return m.get<std::vector<std::string>>();
}

std::vector<std::string> CorpusFiles() {
  std::vector<std::string> names;
  const Json e = Expectations();  // items() refers to it: keep it alive for the loop
  for (auto it = e.begin(); it != e.end(); ++it) names.push_back(it.key());
  return names;
}

std::string TestName(const ::testing::TestParamInfo<std::string>& info) {
  std::string s = fs::path(info.param).stem().string();
  for (char& c : s)
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  return s;
}

class BadInputFile : public ::testing::TestWithParam<std::string> {};

TEST_P(BadInputFile, ExitCodeMessageAndNothingWritten) {
  const std::string name = GetParam();
  const Json e = Expectations().at(name);
  const int code = e.at("exit_code").get<int>();
  const fs::path file = fs::path(testing::SourcePath(kCorpus)) / name;
  ASSERT_TRUE(fs::exists(file)) << file;

  const CliResult v = Cli("validate " + Quote(file));
  EXPECT_EQ(v.code, code) << v.output;
  for (const auto& s : Substrings(e.at("message"))) EXPECT_THAT(v.output, HasSubstr(s));

  const fs::path out = fs::path(::testing::TempDir()) / ("gaintune_bad_inputs_" + fs::path(name).stem().string()) / "x";
  fs::remove_all(out.parent_path());
  fs::create_directories(out.parent_path());
  const CliResult s = Cli("simulate " + Quote(file) + " --out " + Quote(out));
  EXPECT_EQ(s.code, code) << s.output;
  if (code == 0) {
    EXPECT_TRUE(fs::exists(out / "simulation.json")) << s.output;
    if (e.contains("simulate_message")) {
      EXPECT_THAT(s.output, HasSubstr(e["simulate_message"].get<std::string>()));
    }
  } else {
    for (const auto& sub : Substrings(e.at("message"))) EXPECT_THAT(s.output, HasSubstr(sub));
    EXPECT_FALSE(fs::exists(out)) << "a rejected problem wrote " << out;
    EXPECT_THAT(s.output, ::testing::Not(HasSubstr("internal error")));
  }
  fs::remove_all(out.parent_path());
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadInputFile, ::testing::ValuesIn(CorpusFiles()), TestName);

TEST(BadInputCorpus, EveryFileHasAnExpectationAndEveryExpectationAFile) {
  const Json e = Expectations();
  std::set<std::string> files;
  for (const auto& entry : fs::directory_iterator(testing::SourcePath(kCorpus))) {
    const std::string n = entry.path().filename().string();
    if (entry.path().extension() == ".json" && n != "expected.json") files.insert(n);
  }
  for (const auto& n : files) EXPECT_TRUE(e.contains(n)) << n << " has no entry in expected.json";
  for (const auto& [n, x] : e.items()) {
    EXPECT_TRUE(files.count(n)) << "expected.json names " << n << ", which is not in the corpus";
    EXPECT_TRUE(x.contains("exit_code") && x.contains("message")) << n;
    for (const auto& [k, v] : x.items())
      EXPECT_TRUE(k == "exit_code" || k == "message" || k == "simulate_message") << n << ": key " << k;
  }
}

}  // namespace
}  // namespace gaintune
