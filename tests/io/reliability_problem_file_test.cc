// Issue 18, items 3 and 13: the problem-file reader only reads regular files of bounded size
// (a device such as /dev/zero read without end), and a CSV road profile's first row is a row of
// numbers (after a UTF-8 byte order mark) or a header of names, never a silently dropped typo.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <sys/stat.h>

#include <chrono>
#include <functional>
#include <filesystem>
#include <fstream>

#include "gaintune/io/problem_file.h"
#include "test_util.h"

namespace gaintune {
namespace {

namespace fs = std::filesystem;
using io::ProblemError;
using ::testing::HasSubstr;
using Json = nlohmann::json;

fs::path Temp(const std::string& name) {
  fs::path p = fs::path(::testing::TempDir()) / ("gaintune_r18_io_" + name);
  fs::remove_all(p);
  fs::create_directories(p);
  return p;
}

std::string RuntimeErrorOf(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "(no error)";
}

// ---- item 3: ReadTextFileGuarded and LoadProblemFile ----

TEST(ReliabilityProblemFile, DeviceIsRefusedAtOnce) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string m = RuntimeErrorOf([] { io::LoadProblemFile("/dev/zero"); });
  EXPECT_THAT(m, HasSubstr("problem file /dev/zero: is a character device, not a regular file"));
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count(), 5.0);
  EXPECT_THAT(RuntimeErrorOf([] { io::ReadTextFileGuarded("/dev/null", "result file", 100); }),
              HasSubstr("result file /dev/null: is a character device"));
}

TEST(ReliabilityProblemFile, FolderFifoAndMissingFileAreRefused) {
  const fs::path dir = Temp("kinds");
  EXPECT_THAT(RuntimeErrorOf([&] { io::LoadProblemFile(dir.string()); }), HasSubstr("is a directory, not a regular file"));
  const fs::path fifo = dir / "pipe.json";
  ASSERT_EQ(mkfifo(fifo.c_str(), 0600), 0);
  // Opening a FIFO with no writer would block: it must be refused before it is opened.
  EXPECT_THAT(RuntimeErrorOf([&] { io::LoadProblemFile(fifo.string()); }), HasSubstr("is a FIFO"));
  EXPECT_THAT(RuntimeErrorOf([&] { io::LoadProblemFile((dir / "none.json").string()); }),
              HasSubstr("cannot read problem file " + (dir / "none.json").string() + ": No such file"));
}

TEST(ReliabilityProblemFile, SizeLimitIsStatedAndHeld) {
  EXPECT_EQ(io::kMaxProblemFileBytes, 64u << 20);
  const fs::path dir = Temp("size");
  const fs::path f = dir / "p.json";
  std::ofstream(f) << "0123456789";
  EXPECT_EQ(io::ReadTextFileGuarded(f.string(), "file", 10), "0123456789");
  EXPECT_THAT(RuntimeErrorOf([&] { io::ReadTextFileGuarded(f.string(), "file", 9); }),
              HasSubstr("file " + f.string() + ": is 10 bytes, more than the limit of 9 bytes"));
  // A sparse file just over the limit: refused from its size, without reading it.
  const fs::path big = dir / "big.json";
  std::ofstream(big) << "{";
  fs::resize_file(big, io::kMaxProblemFileBytes + 1);
  EXPECT_THAT(RuntimeErrorOf([&] { io::LoadProblemFile(big.string()); }),
              HasSubstr("is 67108865 bytes, more than the limit of 67108864 bytes (64 MiB)"));
}

TEST(ReliabilityProblemFile, ShippedProblemStillLoads) {
  const Problem p = testing::LoadProblem("problems/kubota-m110x.json");
  EXPECT_EQ(p.name, "kubota-m110x");
}

TEST(ReliabilityProblemFileCli, ValidateDevZeroIsBadInput) {
  const auto r = testing::RunCommand(std::string("timeout 60 ") + GAINTUNE_CLI + " validate /dev/zero");
  EXPECT_EQ(r.code, 2) << r.text;
  EXPECT_THAT(r.text, HasSubstr("/dev/zero: is a character device, not a regular file"));
  EXPECT_THAT(r.text, ::testing::Not(HasSubstr("internal error")));
  const fs::path big = Temp("cli") / "big.json";
  std::ofstream(big) << "{";
  fs::resize_file(big, io::kMaxProblemFileBytes + 1);
  const auto b = testing::RunCommand(std::string(GAINTUNE_CLI) + " validate " + big.string());
  EXPECT_EQ(b.code, 2) << b.text;
  EXPECT_THAT(b.text, HasSubstr(big.string() + ": is 67108865 bytes, more than the limit"));
}

// ---- item 13: the first row of a CSV road profile ----

Json CsvProblem() {
  Json j = testing::ReadJson("tests/bad_inputs/csv_trailing_garbage.json");
  j["scenarios"][0]["input"] = Json::parse(R"({"type": "csv", "file": "road.csv"})");
  return j;
}

Problem LoadCsv(const std::string& name, const std::string& csv) {
  const fs::path dir = Temp(name);
  std::ofstream(dir / "road.csv", std::ios::binary) << csv;
  return io::ParseProblem(CsvProblem().dump(), dir.string());
}

std::string CsvError(const std::string& name, const std::string& csv) {
  try {
    LoadCsv(name, csv);
  } catch (const ProblemError& e) {
    return e.what();
  }
  return "(accepted)";
}

TEST(ReliabilityCsv, ByteOrderMarkBeforeNumbersIsStripped) {
  const Problem p = LoadCsv("bom", "\xEF\xBB\xBF" "0,0\n1,0.2\n2,0.2\n");
  // The first row (0, 0) is kept: halfway to the second row the height is 0.1.
  EXPECT_DOUBLE_EQ(p.scenarios[0].input.Value(0.5), 0.1);
  const Problem h = LoadCsv("bom_header", "\xEF\xBB\xBF" "time_s,height_m\n0,0\n1,0.2\n");
  EXPECT_DOUBLE_EQ(h.scenarios[0].input.Value(0.5), 0.1);
}

TEST(ReliabilityCsv, UnparsableFirstRowIsRefusedLikeLaterRows) {
  const std::string first = CsvError("first", "0,0.05x\n0.1,0.01\n0.2,0.02\n");
  EXPECT_THAT(first, HasSubstr("/scenarios/0/input/file"));
  EXPECT_THAT(first, HasSubstr("line 1: expected finite numbers in columns 0 and 1"));
  EXPECT_THAT(first, HasSubstr("header of names"));
  const std::string third = CsvError("third", "0,0\n0.1,0.01\n0.2,0.05x\n");
  EXPECT_THAT(third, HasSubstr("line 3: expected finite numbers in columns 0 and 1"));
  for (const char* row : {"0,inf", "nan,0", "-1,x", "1e,0", ".5m,0", "0", "0;0.1"})
    EXPECT_THAT(CsvError("cell", std::string(row) + "\n1,0.1\n2,0.2\n"), HasSubstr("line 1: expected finite numbers"))
        << row;
  // A BOM before a broken row does not hide it.
  EXPECT_THAT(CsvError("bom_bad", "\xEF\xBB\xBF" "0,0.05x\n1,0.1\n2,0.2\n"), HasSubstr("line 1: expected"));
}

TEST(ReliabilityCsv, HeadersOfNamesAreStillSkipped) {
  for (const char* header : {"time_s,height_m", "\"t\",\"z\"", "t, z [m], note", "# comment\nt,z\ns,m", "t,z\r"}) {
    const Problem p = LoadCsv("header", std::string(header) + "\n0,0\n1,0.2\n");
    EXPECT_DOUBLE_EQ(p.scenarios[0].input.Value(0.5), 0.1) << header;
  }
  // A header after the first row of numbers is a broken row.
  EXPECT_THAT(CsvError("late_header", "0,0\nt,z\n1,0.2\n"), HasSubstr("line 2: expected finite numbers"));
}

}  // namespace
}  // namespace gaintune
