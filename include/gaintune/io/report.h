// What a run hands the user: the summary table on the terminal, and the output folder
// (result JSON, one CSV per design and scenario, plots), every file written atomically.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "gaintune/core/evaluation.h"
#include "gaintune/core/problem.h"
#include "gaintune/io/output_sink.h"
#include "gaintune/io/plots.h"
#include "gaintune/io/result_file.h"

namespace gaintune::io {

// Readable table of the main metrics per design and scenario.
std::string SummaryTable(const Problem& problem, const std::vector<DesignResult>& designs);

struct OutputFiles {
  std::vector<std::string> written;   // relative paths put into the sink
  std::vector<std::string> warnings;  // e.g. a plot that could not be made
};

// Raised by the writers below when `cancelled` turns true between two files.
struct WriteCancelled : std::runtime_error {
  WriteCancelled() : std::runtime_error("cancelled while writing") {}
};

// Puts into `sink` (which has begun): <json_name>, csv/<design>__<scenario>.csv,
// plots/<scenario>.png (y, xs, u and body acceleration of every design) and
// plots/<design>/<scenario>.png (the passive design, K = 0, against that design). `cancelled`
// (may be empty) is asked before each file. Throws std::runtime_error when a file cannot be
// stored.
OutputFiles WriteRunOutputs(const Problem& problem, const std::vector<DesignResult>& designs,
                            const RunInfo& info, OutputSink& sink, const std::string& json_name,
                            const std::function<bool()>& cancelled = {});

// Renders panels with PlotPanels into the sink at relative_path; "" or the reason it failed.
std::string PutPlot(OutputSink& sink, const std::string& relative_path, const std::string& title,
                    const std::string& xlabel, const std::vector<Panel>& panels, int columns = 2,
                    int width_px = 1000, int height_px = 750);

}  // namespace gaintune::io
