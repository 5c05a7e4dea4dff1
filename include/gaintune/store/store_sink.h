// An output sink into the job store: the set of a job's files is kept in memory (files made by
// gnuplot go through a private scratch folder) and written into the store in one transaction at
// Commit(): a reader sees all of the set or none of it.
#pragma once

#include <functional>
#include <map>
#include <string>
#include <vector>

#include "gaintune/io/output_sink.h"
#include "gaintune/store/store.h"

namespace gaintune::store {

class StoreSink : public io::OutputSink {
 public:
  // scratch_root: a folder for the scratch space (a fresh subfolder is made in it). discard: when
  // it returns true at Commit(), the set is dropped instead of stored (a job stopped by a server
  // shutdown: it is re-queued and its outputs are not wanted).
  StoreSink(Store& store, std::string job_id, std::string scratch_root, std::function<bool()> discard = {});
  ~StoreSink() override;
  void Begin() override;
  void Put(const std::string& relative_path, const std::string& content) override;
  std::string ScratchPath(const std::string& relative_path) override;
  void PutFile(const std::string& relative_path, const std::string& local_path) override;
  std::vector<std::string> Commit() override;
  void Abort() override;
  std::string Describe() const override { return "store job " + job_id_; }

 private:
  void RemoveScratch();
  Store& store_;
  std::string job_id_, scratch_root_, scratch_;
  std::function<bool()> discard_;
  std::map<std::string, std::string> pending_;
};

}  // namespace gaintune::store
