// Training curves of a run folder as PNG pictures: loss, learning rate and validation mIoU against
// step, from metrics.jsonl (MetricsLogHook) and eval.jsonl (write_eval_record).
// Not for: drawing (limoe/viz/line_plot.h) or writing the logs (metrics_log.h).
#pragma once

#include <string>
#include <vector>

#include "limoe/viz/line_plot.h"

namespace limoe::stages {

struct RunCurves {
  std::vector<viz::PlotSeries> losses;  // one series per key of "losses", in first-seen order
  viz::PlotSeries lr;                   // "lr"
  viz::PlotSeries val_miou;             // eval.jsonl "miou" (empty when there is no eval.jsonl)
};

// Reads <run_dir>/metrics.jsonl (required) and <run_dir>/eval.jsonl (optional). Throws naming the
// file and line for a line that is not a JSON object, lacks a numeric "step", has a non-numeric
// "lr" or a "losses" that is not an object of numbers; and names the folder when metrics.jsonl is
// missing or holds no record.
RunCurves read_run_curves(const std::string& run_dir);

// Writes loss.png, lr.png (log axis when every lr > 0) and, when there are eval records,
// val_miou.png into out_dir (created; atomically each). Returns the paths written.
std::vector<std::string> write_run_plots(const RunCurves& curves, const std::string& out_dir);

}  // namespace limoe::stages
