// Output sets are all-or-nothing (issue 18, items 5 to 8): the folder sink stages the whole set
// and swaps it in at the end, keeps what the set does not write, locks the folder, refuses bad
// destinations up front and cleans up after killed runs.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <sstream>

#include "gaintune/io/output_sink.h"
#include "test_util.h"

namespace gaintune::io {
namespace {

namespace fs = std::filesystem;
using ::testing::HasSubstr;

fs::path Fresh(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / ("gaintune_sink_" + name);
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::string Read(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

void Write(const fs::path& p, const std::string& s) {
  fs::create_directories(p.parent_path());
  std::ofstream(p) << s;
}

// Names in `dir` that start with '.', except the lock file.
std::vector<std::string> Hidden(const fs::path& dir) {
  std::vector<std::string> out;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string f = e.path().filename().string();
    if (f[0] == '.' && f.size() > 5 && f.substr(f.size() - 5) != ".lock") out.push_back(f);
  }
  return out;
}

TEST(FolderSink, TheNewSetReplacesTheOldAsAWholeAndKeepsWhatItDoesNotWrite) {
  const fs::path root = Fresh("swap");
  const fs::path out = root / "out";
  Write(out / "result.json", "old");
  Write(out / "csv" / "old_design__step.csv", "old");
  Write(out / "firmware" / "gt_lqr.c", "firmware");
  FolderSink sink(out.string());
  sink.Begin();
  sink.Put("result.json", "new");
  sink.Put("csv/lqr__step.csv", "1,2\n");
  // Nothing is visible before the commit.
  EXPECT_EQ(Read(out / "result.json"), "old");
  EXPECT_FALSE(fs::exists(out / "csv" / "lqr__step.csv"));
  const auto files = sink.Commit();
  ASSERT_EQ(files.size(), 2u);
  EXPECT_EQ(files[0], (out / "result.json").string());
  EXPECT_EQ(Read(out / "result.json"), "new");
  EXPECT_TRUE(fs::exists(out / "csv" / "lqr__step.csv"));
  EXPECT_FALSE(fs::exists(out / "csv" / "old_design__step.csv"));  // csv/ belongs to the new set
  EXPECT_EQ(Read(out / "firmware" / "gt_lqr.c"), "firmware");     // firmware/ is not the set's
  EXPECT_TRUE(Hidden(root).empty());
}

TEST(FolderSink, AnAbortedOrAbandonedSetLeavesThePreviousOneUntouched) {
  const fs::path root = Fresh("abort");
  const fs::path out = root / "out";
  Write(out / "result.json", "old");
  {
    FolderSink sink(out.string());
    sink.Begin();
    sink.Put("result.json", "new");
    sink.Put("plots/a.png", "png");
    sink.Abort();
  }
  {
    FolderSink sink(out.string());
    sink.Begin();
    sink.Put("result.json", "new");
  }  // destroyed without Commit: aborts
  EXPECT_EQ(Read(out / "result.json"), "old");
  EXPECT_FALSE(fs::exists(out / "plots"));
  EXPECT_TRUE(Hidden(root).empty());
}

TEST(FolderSink, ASecondRunIntoTheSameFolderIsRefused) {
  const fs::path root = Fresh("lock");
  FolderSink first((root / "out").string());
  first.Begin();
  FolderSink second((root / "out").string());
  try {
    second.Begin();
    FAIL() << "no error";
  } catch (const OutputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("in use by another gaintune run"));
  }
  first.Put("a.txt", "a");
  first.Commit();
  second.Begin();  // free again
  second.Abort();
}

TEST(FolderSink, BadDestinationsAreRefusedWithTheRealReason) {
  const fs::path root = Fresh("bad");
  Write(root / "file", "x");
  try {
    FolderSink((root / "file").string()).Begin();
    FAIL();
  } catch (const OutputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("exists and is not a folder"));
  }
  try {
    FolderSink((root / "file" / "out").string()).Begin();  // the parent is a file
    FAIL();
  } catch (const OutputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("output folder"));
    EXPECT_THAT(e.what(), ::testing::Not(HasSubstr("Success")));
  }
  fs::create_symlink(root / "missing", root / "dangling");
  try {
    FolderSink((root / "dangling").string()).Begin();
    FAIL();
  } catch (const OutputError& e) {
    EXPECT_THAT(e.what(), HasSubstr("is a symbolic link to"));
  }
  EXPECT_THROW(FolderSink("").Begin(), OutputError);
  FolderSink ok((root / "ok").string());
  ok.Begin();
  EXPECT_THROW(ok.Put("../escape", "x"), std::invalid_argument);
  EXPECT_THROW(ok.Put("/abs", "x"), std::invalid_argument);
  ok.Abort();
}

TEST(FolderSink, LeftoversOfAKilledRunAreRemovedByTheNextRun) {
  const fs::path root = Fresh("leftover");
  Write(root / ".out.staging-999999-0" / "plots" / "big.png", std::string(1000, 'x'));
  FolderSink sink((root / "out").string());
  sink.Begin();
  EXPECT_FALSE(fs::exists(root / ".out.staging-999999-0"));
  sink.Put("a.txt", "a");
  sink.Commit();
}

TEST(FolderSink, ExternalToolsWriteIntoTheScratchSpace) {
  const fs::path root = Fresh("scratch");
  FolderSink sink((root / "out").string());
  sink.Begin();
  const std::string local = sink.ScratchPath("plots/x.png");
  Write(local, "png");
  sink.PutFile("plots/x.png", local);
  sink.Commit();
  EXPECT_EQ(Read(root / "out" / "plots" / "x.png"), "png");
  EXPECT_FALSE(fs::exists(root / "out" / ".scratch"));
}

TEST(MemorySink, HoldsTheCommittedSet) {
  MemorySink sink;
  sink.Begin();
  sink.Put("b.txt", "b");
  const std::string local = sink.ScratchPath("a.png");
  Write(local, "a");
  sink.PutFile("a.png", local);
  EXPECT_TRUE(sink.files().empty());
  const auto names = sink.Commit();
  EXPECT_EQ(names, (std::vector<std::string>{"a.png", "b.txt"}));
  EXPECT_EQ(sink.files().at("a.png"), "a");
  EXPECT_FALSE(fs::exists(local));
}

}  // namespace
}  // namespace gaintune::io
