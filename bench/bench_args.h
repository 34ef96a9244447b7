// Command-line pieces the bench drivers share: `--name value` options read from a table, and the
// --precision flag (fp32 | bf16 | both) as the list of precisions to run. Not for: the tools' CLI
// (tools/ has its own parser with strict errors per subcommand).
#pragma once

#include <functional>
#include <iostream>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "backbones/precision.h"

namespace limoe::bench {

struct BenchOption {
  std::string flag;                             // "--reps"
  std::function<void(const std::string&)> set;  // stores the value
};

// Reads `--flag value` pairs into the table's setters. Returns the exit code when the run should
// stop: 0 after --help, 2 after an unknown flag (both print `usage` to stderr); nullopt to go on.
// A flag without its value throws std::runtime_error naming the flag.
inline std::optional<int> parse_bench_args(int argc, char** argv, const std::vector<BenchOption>& options,
                                           const std::string& usage) {
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    const BenchOption* known = nullptr;
    for (const auto& o : options)
      if (o.flag == a) known = &o;
    if (!known) {
      std::cerr << usage << "\n";
      return a == "--help" ? 0 : 2;
    }
    if (i + 1 >= argc) throw std::runtime_error(a + ": missing value");
    known->set(argv[++i]);
  }
  return std::nullopt;
}

// --precision: "fp32", "bf16" or "both" (fp32 first, then the same model folded and cast to bf16,
// backbones/precision.h). `who` names the run in the error when the CPU has no bf16.
inline std::vector<backbones::Precision> precisions_from_flag(const std::string& precision, const std::string& who) {
  if (precision != "fp32" && precision != "bf16" && precision != "both")
    throw std::invalid_argument("--precision: expected fp32, bf16 or both, got \"" + precision + "\"");
  std::vector<backbones::Precision> precisions;
  if (precision != "bf16") precisions.push_back(backbones::Precision::kFloat32);
  if (precision != "fp32") {
    backbones::require_bf16(who + " --precision " + precision);
    precisions.push_back(backbones::Precision::kBFloat16);
  }
  return precisions;
}

}  // namespace limoe::bench
