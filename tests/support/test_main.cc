// Catch2 main for every test binary: fixes the thread count (LibTorch starts with 1 here) so a
// test sees the same runtime as the tool, and seeds torch for reproducible random inputs.
#define CATCH_CONFIG_RUNNER
#include <ATen/Parallel.h>
#include <torch/types.h>
#include <torch/utils.h>

#include "limoe/io/process_setup.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>
int main(int argc, char* argv[]) {
  limoe::io::prepare_process(argv);
  at::set_num_threads(2);
  torch::manual_seed(0);
  return Catch::Session().run(argc, argv);
}
