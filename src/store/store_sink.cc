#include "gaintune/store/store_sink.h"

#include <stdlib.h>

#include <cerrno>
#include <cstring>

#include <filesystem>
#include <fstream>
#include <sstream>

namespace gaintune::store {

namespace fs = std::filesystem;

StoreSink::StoreSink(Store& store, std::string job_id, std::string scratch_root, std::function<bool()> discard)
    : store_(store), job_id_(std::move(job_id)), scratch_root_(std::move(scratch_root)), discard_(std::move(discard)) {}

StoreSink::~StoreSink() { RemoveScratch(); }

void StoreSink::Begin() {
  pending_.clear();
  RemoveScratch();
  std::error_code ec;
  fs::create_directories(scratch_root_, ec);
  std::string tmpl = scratch_root_ + "/job-" + job_id_ + "-XXXXXX";
  if (!mkdtemp(tmpl.data()))
    throw io::OutputError("store job " + job_id_ + ": cannot make a scratch folder in " + scratch_root_ + ": " +
                          std::strerror(errno));
  scratch_ = tmpl;
}

void StoreSink::Put(const std::string& relative_path, const std::string& content) {
  io::CheckRelativePath(relative_path);
  pending_[relative_path] = content;
}

std::string StoreSink::ScratchPath(const std::string& relative_path) {
  io::CheckRelativePath(relative_path);
  if (scratch_.empty()) throw std::runtime_error("store sink: ScratchPath before Begin");
  const fs::path p = fs::path(scratch_) / relative_path;
  fs::create_directories(p.parent_path());
  return p.string();
}

void StoreSink::PutFile(const std::string& relative_path, const std::string& local_path) {
  io::CheckRelativePath(relative_path);
  std::ifstream in(local_path, std::ios::binary);
  if (!in) throw std::runtime_error("store sink: cannot read " + local_path);
  std::ostringstream os;
  os << in.rdbuf();
  pending_[relative_path] = os.str();
  std::error_code ec;
  fs::remove(local_path, ec);
}

std::vector<std::string> StoreSink::Commit() {
  std::vector<std::string> paths;
  for (const auto& [p, c] : pending_) paths.push_back(p);
  if (!discard_ || !discard_()) store_.PutArtifacts(job_id_, pending_);  // one transaction
  pending_.clear();
  RemoveScratch();
  return paths;
}

void StoreSink::Abort() {
  pending_.clear();
  RemoveScratch();
}

void StoreSink::RemoveScratch() {
  if (scratch_.empty()) return;
  std::error_code ec;
  fs::remove_all(scratch_, ec);
  scratch_.clear();
}

}  // namespace gaintune::store
