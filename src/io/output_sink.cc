#include "gaintune/io/output_sink.h"

#include <atomic>
#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <set>
#include <signal.h>
#include <sstream>
#include <sys/file.h>
#include <unistd.h>

namespace gaintune::io {
namespace fs = std::filesystem;
namespace {

std::atomic<long> g_counter{0};

std::string Errno() { return std::strerror(errno); }

void WriteWhole(const fs::path& path, const std::string& content) {
  std::error_code ec;
  fs::create_directories(path.parent_path(), ec);
  if (ec) throw std::runtime_error("cannot create folder '" + path.parent_path().string() + "': " + ec.message());
  FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) throw std::runtime_error("cannot write '" + path.string() + "': " + Errno());
  const size_t n = content.empty() ? 0 : std::fwrite(content.data(), 1, content.size(), f);
  const int err = n == content.size() ? 0 : errno;
  if (std::fclose(f) != 0 || err != 0) {
    const std::string why = std::strerror(err ? err : errno);
    fs::remove(path, ec);
    throw std::runtime_error("cannot write '" + path.string() + "': " + why);
  }
}

std::string TopLevel(const std::string& rel) { return rel.substr(0, rel.find('/')); }

}  // namespace

void CheckRelativePath(const std::string& rel) {
  if (rel.empty() || rel.front() == '/' || rel.back() == '/')
    throw std::invalid_argument("output file '" + rel + "': must be a relative path of a file");
  std::stringstream ss(rel);
  std::string part;
  while (std::getline(ss, part, '/'))
    if (part.empty() || part == "." || part == "..")
      throw std::invalid_argument("output file '" + rel + "': no empty, '.' or '..' components");
}

// ---------------------------------------------------------------------------------------------
FolderSink::FolderSink(std::string dir) : dir_(std::move(dir)) {}

FolderSink::~FolderSink() {
  if (active_) {
    try {
      Abort();
    } catch (...) {
    }
  }
}

std::string FolderSink::Describe() const { return "folder " + dir_; }

void FolderSink::Begin() {
  if (dir_.empty()) throw OutputError("output folder: the path is empty");
  fs::path target = fs::path(dir_).lexically_normal();
  if (target.filename().empty()) target = target.parent_path();  // "out/" -> "out"
  std::error_code ec;
  const auto st = fs::symlink_status(target, ec);
  if (fs::is_symlink(st)) {
    const fs::path resolved = fs::canonical(target, ec);
    if (ec || !fs::is_directory(resolved))
      throw OutputError("output folder " + dir_ + ": is a symbolic link to " + fs::read_symlink(target, ec).string() +
                        ", which is not an existing folder");
    target = resolved;  // swap the folder the link points to, keep the link
  } else if (fs::exists(st) && !fs::is_directory(st)) {
    throw OutputError("output folder " + dir_ + ": exists and is not a folder");
  }
  if (target.filename() == "." || target.filename() == "..") target = fs::absolute(target, ec).lexically_normal();
  const fs::path parent = target.has_parent_path() ? target.parent_path() : fs::path(".");
  const std::string name = target.filename().string();
  if (fs::exists(parent, ec) && !fs::is_directory(parent, ec))
    throw OutputError("output folder " + dir_ + ": " + parent.string() + " is a file, not a folder");
  fs::create_directories(parent, ec);
  if (ec) throw OutputError("output folder " + dir_ + ": cannot create " + parent.string() + ": " + ec.message());
  if (!fs::is_directory(parent, ec)) throw OutputError("output folder " + dir_ + ": " + parent.string() + " is not a folder");
  // The lock: one run at a time into one folder.
  const fs::path lock = parent / ("." + name + ".lock");
  lock_fd_ = ::open(lock.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd_ < 0) throw OutputError("output folder " + dir_ + ": cannot write into " + parent.string() + ": " + Errno());
  if (::flock(lock_fd_, LOCK_EX | LOCK_NB) != 0) {
    const int err = errno;
    char buf[32] = {0};
    const ssize_t got = ::pread(lock_fd_, buf, sizeof buf - 1, 0);
    ::close(lock_fd_);
    lock_fd_ = -1;
    if (err == EWOULDBLOCK)
      throw OutputError("output folder " + dir_ + ": in use by another gaintune run" +
                        (got > 0 ? " (pid " + std::string(buf, static_cast<size_t>(got)) + ")" : std::string()) +
                        "; wait for it to finish or choose another --out");
    throw OutputError("output folder " + dir_ + ": cannot lock " + lock.string() + ": " + std::strerror(err));
  }
  const std::string pid = std::to_string(::getpid());
  if (::ftruncate(lock_fd_, 0) == 0) {
    const ssize_t w = ::pwrite(lock_fd_, pid.data(), pid.size(), 0);
    (void)w;  // the pid is only for the message of a second run
  }
  // Leftovers of killed runs into this folder (we hold the lock: no live run owns them).
  const std::string staging_prefix = "." + name + ".staging-", old_prefix = "." + name + ".old-";
  for (const auto& e : fs::directory_iterator(parent, ec)) {
    const std::string f = e.path().filename().string();
    if (f.rfind(staging_prefix, 0) == 0 || f.rfind(old_prefix, 0) == 0) {
      std::error_code ec2;
      fs::remove_all(e.path(), ec2);
    }
  }
  staging_ = (parent / (staging_prefix + pid + "-" + std::to_string(g_counter++))).string();
  if (!fs::create_directory(staging_, ec) || ec) {
    const std::string why = ec ? ec.message() : "exists";
    ::close(lock_fd_);
    lock_fd_ = -1;
    throw OutputError("output folder " + dir_ + ": cannot write into " + parent.string() + ": " + why);
  }
  dir_ = target.string();
  files_.clear();
  active_ = true;
}

void FolderSink::Put(const std::string& rel, const std::string& content) {
  if (!active_) throw std::logic_error("FolderSink::Put before Begin");
  CheckRelativePath(rel);
  WriteWhole(fs::path(staging_) / rel, content);
  files_.push_back(rel);
}

std::string FolderSink::ScratchPath(const std::string& rel) {
  if (!active_) throw std::logic_error("FolderSink::ScratchPath before Begin");
  CheckRelativePath(rel);
  std::string flat = rel;
  for (char& c : flat)
    if (c == '/') c = '_';
  const fs::path scratch = fs::path(staging_) / ".scratch";
  std::error_code ec;
  fs::create_directories(scratch, ec);
  if (ec) throw std::runtime_error("cannot create '" + scratch.string() + "': " + ec.message());
  return (scratch / (std::to_string(g_counter++) + "-" + flat)).string();
}

void FolderSink::PutFile(const std::string& rel, const std::string& local) {
  if (!active_) throw std::logic_error("FolderSink::PutFile before Begin");
  CheckRelativePath(rel);
  const fs::path to = fs::path(staging_) / rel;
  std::error_code ec;
  fs::create_directories(to.parent_path(), ec);
  if (ec) throw std::runtime_error("cannot create folder '" + to.parent_path().string() + "': " + ec.message());
  fs::rename(local, to, ec);
  if (ec) throw std::runtime_error("cannot move '" + local + "' to '" + to.string() + "': " + ec.message());
  files_.push_back(rel);
}

std::vector<std::string> FolderSink::Commit() {
  if (!active_) throw std::logic_error("FolderSink::Commit before Begin");
  std::error_code ec;
  fs::remove_all(fs::path(staging_) / ".scratch", ec);
  const fs::path target(dir_);
  std::set<std::string> owned;
  for (const auto& f : files_) owned.insert(TopLevel(f));
  fs::path old;  // where the previous set ends up
  if (!fs::exists(target, ec)) {
    if (::rename(staging_.c_str(), target.c_str()) != 0)
      throw std::runtime_error("cannot move the new files into '" + dir_ + "': " + Errno());
  } else if (::renameat2(AT_FDCWD, staging_.c_str(), AT_FDCWD, target.c_str(), RENAME_EXCHANGE) == 0) {
    old = staging_;  // the exchange left the previous folder at the staging path
  } else {
    // No atomic exchange on this file system: move the old folder aside, then the new one in.
    old = staging_ + ".old";
    if (::rename(target.c_str(), old.c_str()) != 0)
      throw std::runtime_error("cannot replace '" + dir_ + "': " + Errno());
    if (::rename(staging_.c_str(), target.c_str()) != 0) {
      const std::string why = Errno();
      if (::rename(old.c_str(), target.c_str()) != 0) { /* leave it for the next run's clean-up */ }
      throw std::runtime_error("cannot move the new files into '" + dir_ + "': " + why);
    }
  }
  if (!old.empty()) {
    // Keep what the new set does not write (firmware/ beside a result, ...).
    for (const auto& e : fs::directory_iterator(old, ec)) {
      const std::string f = e.path().filename().string();
      if (owned.count(f) || f.rfind(".tmp.", 0) == 0) continue;
      std::error_code ec2;
      fs::rename(e.path(), target / f, ec2);
    }
    fs::remove_all(old, ec);
  }
  active_ = false;
  if (lock_fd_ >= 0) ::close(lock_fd_);
  lock_fd_ = -1;
  std::vector<std::string> out;
  for (const auto& f : files_) out.push_back((target / f).string());
  return out;
}

void FolderSink::Abort() {
  if (!staging_.empty()) {
    std::error_code ec;
    fs::remove_all(staging_, ec);
  }
  active_ = false;
  files_.clear();
  if (lock_fd_ >= 0) ::close(lock_fd_);
  lock_fd_ = -1;
}

// ---------------------------------------------------------------------------------------------
MemorySink::~MemorySink() {
  if (!scratch_.empty()) {
    std::error_code ec;
    fs::remove_all(scratch_, ec);
  }
}

void MemorySink::Begin() { pending_.clear(); }

void MemorySink::Put(const std::string& rel, const std::string& content) {
  CheckRelativePath(rel);
  pending_[rel] = content;
}

std::string MemorySink::ScratchPath(const std::string& rel) {
  CheckRelativePath(rel);
  if (scratch_.empty()) {
    std::string tmpl = (fs::temp_directory_path() / "gaintune-scratch-XXXXXX").string();
    if (!::mkdtemp(tmpl.data())) throw std::runtime_error("cannot create a scratch folder: " + Errno());
    scratch_ = tmpl;
  }
  std::string flat = rel;
  for (char& c : flat)
    if (c == '/') c = '_';
  return (fs::path(scratch_) / (std::to_string(g_counter++) + "-" + flat)).string();
}

void MemorySink::PutFile(const std::string& rel, const std::string& local) {
  CheckRelativePath(rel);
  std::ifstream in(local, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read '" + local + "'");
  std::ostringstream os;
  os << in.rdbuf();
  pending_[rel] = os.str();
  std::error_code ec;
  fs::remove(local, ec);
}

std::vector<std::string> MemorySink::Commit() {
  std::vector<std::string> out;
  for (auto& [k, v] : pending_) {
    out.push_back(k);
    committed_[k] = std::move(v);
  }
  pending_.clear();
  return out;
}

void MemorySink::Abort() { pending_.clear(); }

}  // namespace gaintune::io
