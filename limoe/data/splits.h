// Label-efficient splits: which training scans keep their labels at 1/5/10/25/100 %.
// Not for: train/val/test membership of a dataset (the readers' sequence or version options).
#pragma once

#include <string>
#include <vector>

namespace limoe::data {

// Every k-th scan id of `ids` (in the given order) with k = round(100 / percent), starting at the
// first; at least one scan when ids is non-empty. percent in (0, 100]; throws otherwise.
std::vector<std::string> uniform_split(const std::vector<std::string>& ids, double percent);

// Writes a split file: a header line "# limoe split percent=<p> of <n> scans" then one id a line
// (atomically). Reading back gives the ids in order; throws naming the file when it is missing,
// empty or malformed.
void write_split_file(const std::string& path, const std::vector<std::string>& ids, double percent,
                      size_t total);
std::vector<std::string> read_split_file(const std::string& path);

// The standard fractions of the paper's tables.
inline const std::vector<double>& standard_split_percents() {
  static const std::vector<double> kPercents{1, 5, 10, 25, 100};
  return kPercents;
}

// The official SemanticKITTI sequences of a split name: train 00-07, 09, 10; val 08; test 11-21
// (docs/formats.md §1). Empty for any other name.
std::vector<std::string> kitti_split_sequences(const std::string& split);

// Writes split_<p>pct.txt for every standard fraction into `folder`; returns the paths.
std::vector<std::string> write_standard_splits(const std::string& folder,
                                               const std::vector<std::string>& ids);

}  // namespace limoe::data
