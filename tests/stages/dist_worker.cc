// dist_worker: trains the tiny task as one rank of a data-parallel run and leaves its final
// checkpoint in --out; test_distributed.cc launches it as 1 and as 2 processes.
// Usage: dist_worker --out DIR --batch B [--steps S] [--nproc N] [--fail-rank R]
//        [--world-size W --rank R (--master-addr A --master-port P | --store-file F)]
#include <ATen/Parallel.h>

#include <cstdlib>
#include <iostream>
#include <string>

#include "stages/engine/launcher.h"
#include "stages/engine/trainer.h"
#include "tests/stages/engine_fixtures.h"
#include "limoe/io/process_setup.h"

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  std::string out, store_file, master_addr = "127.0.0.1";
  int batch = 2, steps = 4, nproc = 1, world = 1, rank = 0, port = 0, fail_rank = -1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string k = argv[i], v = argv[i + 1];
    if (k == "--out") out = v;
    else if (k == "--batch") batch = std::stoi(v);
    else if (k == "--steps") steps = std::stoi(v);
    else if (k == "--nproc") nproc = std::stoi(v);
    else if (k == "--world-size") world = std::stoi(v);
    else if (k == "--rank") rank = std::stoi(v);
    else if (k == "--master-addr") master_addr = v;
    else if (k == "--master-port") port = std::stoi(v);
    else if (k == "--store-file") store_file = v;
    else if (k == "--fail-rank") fail_rank = std::stoi(v);
    else {
      std::cerr << "dist_worker: unknown argument " << k << "\n";
      return 2;
    }
  }
  if (nproc > 1) return limoe::stages::launch_local_processes(nproc, argc, argv);
  try {
    at::set_num_threads(1);
    if (rank == fail_rank) {
      std::cerr << "dist_worker: rank " << rank << " fails on purpose\n";
      return 3;
    }
    limoe::stages::DistributedOptions d;
    d.world_size = world;
    d.rank = rank;
    d.master_addr = master_addr;
    d.master_port = port;
    d.store_file = store_file;
    d.timeout_s = 60;
    auto dist = limoe::stages::init_distributed(d);
    // No dropout: masks cannot match between one and two processes; everything else must.
    limoe::test::TinyTask task(64, 0.0);
    auto cfg = limoe::test::tiny_engine_config(batch, 1, 1);
    cfg.train.max_steps = steps;
    cfg.optimizer.clip_grad_norm = 5.0;
    limoe::stages::RunOptions opts;
    opts.work_dir = out;
    opts.distributed = dist;
    opts.progress = false;
    limoe::stages::Trainer trainer(task, cfg, opts);
    trainer.train();
    // Every rank's weights must agree; rank 0 checks against the others and fails if not.
    auto w = torch::cat({task.net->backbone->weight.flatten(), task.net->head->weight.flatten()}).contiguous();
    auto all = dist->all_gather(w);
    for (size_t r = 1; r < all.size(); ++r)
      if (!all[r].equal(all[0])) {
        std::cerr << "dist_worker: rank " << r << " weights differ from rank 0\n";
        return 4;
      }
    std::cout << "dist_worker rank " << rank << "/" << world << " done, step " << trainer.step() << "\n";
  } catch (const std::exception& e) {
    std::cerr << "dist_worker: error: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
