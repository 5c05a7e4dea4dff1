// Where a job's artifacts go: one set of files (result.json, CSV, plots, firmware) that appears
// all at once or not at all. A folder on disk (the CLI) or memory (the service's store, tests).
//
// The life of a set: Begin() (claims the destination: checks that it can be written, locks it),
// then Put / PutFile for each file, then Commit() (the set appears) or Abort() (nothing changes).
// A sink that is destroyed without Commit() aborts.
#pragma once

#include <map>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaintune::io {

// A destination that cannot be used (not writable, locked by another run, a file where a folder
// must be): bad input, raised by Begin() before any work is done.
struct OutputError : std::invalid_argument {
  using std::invalid_argument::invalid_argument;
};

class OutputSink {
 public:
  virtual ~OutputSink() = default;
  // Claims the destination. Throws OutputError with the real reason when it cannot be written.
  virtual void Begin() = 0;
  // Adds a file of the set; relative_path uses '/' ("csv/lqr__road_step.csv"). Throws
  // std::runtime_error when it cannot be stored (disk full, ...).
  virtual void Put(const std::string& relative_path, const std::string& content) = 0;
  // A local path where an external tool (gnuplot) may write a file of the set, inside the sink's
  // scratch space; then PutFile(relative_path, that path) moves it into the set.
  virtual std::string ScratchPath(const std::string& relative_path) = 0;
  virtual void PutFile(const std::string& relative_path, const std::string& local_path) = 0;
  // Makes the set visible at once; returns the paths of its files as a reader sees them
  // (folder sink: "<dir>/result.json"; memory sink: the relative paths).
  virtual std::vector<std::string> Commit() = 0;
  // Drops the set: the destination is as it was before Begin().
  virtual void Abort() = 0;
  // "folder results/kubota-m110x", for messages.
  virtual std::string Describe() const = 0;
};

// A folder. The set is written into a hidden staging folder beside the target
// (<parent>/.<name>.staging-<pid>-<n>) and swapped in by one rename (renameat2 RENAME_EXCHANGE
// when the target exists). The top-level entries the set writes (result.json, csv/, plots/, ...)
// replace the old ones as units; other top-level entries of the old folder (firmware/ beside a
// tune's result) are kept. A lock file <parent>/.<name>.lock (flock) is held from Begin() to
// Commit()/Abort(): a second run into the same folder is refused with a message naming it.
// Begin() removes the staging folders of runs that were killed (their pid is gone).
class FolderSink : public OutputSink {
 public:
  explicit FolderSink(std::string dir);
  ~FolderSink() override;
  void Begin() override;
  void Put(const std::string& relative_path, const std::string& content) override;
  std::string ScratchPath(const std::string& relative_path) override;
  void PutFile(const std::string& relative_path, const std::string& local_path) override;
  std::vector<std::string> Commit() override;
  void Abort() override;
  std::string Describe() const override;
  const std::string& dir() const { return dir_; }

 private:
  std::string dir_, staging_;
  int lock_fd_ = -1;
  std::vector<std::string> files_;  // relative paths put so far
  bool active_ = false;
};

// Memory: the files of the set, readable after Commit(). Its scratch space is a private
// temporary folder removed with the sink.
class MemorySink : public OutputSink {
 public:
  MemorySink() = default;
  ~MemorySink() override;
  void Begin() override;
  void Put(const std::string& relative_path, const std::string& content) override;
  std::string ScratchPath(const std::string& relative_path) override;
  void PutFile(const std::string& relative_path, const std::string& local_path) override;
  std::vector<std::string> Commit() override;
  void Abort() override;
  std::string Describe() const override { return "memory"; }
  // After Commit(): relative path -> content.
  const std::map<std::string, std::string>& files() const { return committed_; }

 private:
  std::map<std::string, std::string> pending_, committed_;
  std::string scratch_;
};

// Checks a relative path of a set: non-empty, no "..", no leading '/', no empty component.
// Throws std::invalid_argument.
void CheckRelativePath(const std::string& relative_path);

}  // namespace gaintune::io
