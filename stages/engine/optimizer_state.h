// AdamW's state (moments, step counts, group options) restored from the archive
// torch::optim::AdamW::save writes, read by limoe/io/pth's bounded reader: torch's own
// Optimizer::load needs an InputArchive, which compiles the archive's TorchScript source.
// Not for: writing the state (checkpoint.h optimizer_state keeps torch's writer, so old and new
// checkpoints are the same format).
#pragma once

#include <torch/torch.h>

#include <string>

namespace limoe::stages {

// Restores into `optimizer` what AdamW::save wrote into `bytes` (format "1.5.0"), as LibTorch
// 1.13's AdamW::load does: for group i and parameter j, the state saved under the file's key
// params/j of group i (step, exp_avg, exp_avg_sq, max_exp_avg_sq when amsgrad). The group options
// in the file are read (their kinds checked) but not applied: like LibTorch's load, the optimizer
// keeps its own (the config's). A parameter without saved state has none after the call. Every
// check runs before anything changes: the group count and sizes, each moment's dtype and shape
// against its parameter, the running maximum an amsgrad group needs, no state given to two
// parameters. Throws naming `source`: "<source> (optimizer state): malformed torch archive: ..."
// for broken bytes, "<source>: optimizer state does not fit this optimizer (...)" for another
// layout, "<source>: unreadable optimizer state field "<path>": ..." for a field of the wrong kind.
void restore_adamw_state(torch::optim::AdamW& optimizer, const std::string& bytes, const std::string& source);

}  // namespace limoe::stages
