// bench_sms: SMS inference at paper size (FRNet + MinkUNet-34 + SPVCNN with 16-class heads and the
// MoE layer over their logits) on the real nuScenes fixture scan: scans/s, ms per net, parameter
// count and peak memory, beside the paper's 85.8 M parameters and 8.3 FPS (GPU).
// Not for: correctness (tests/stages/test_sms.cc) or training speed.
#include <torch/torch.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <stdexcept>
#include <string>
#include <vector>

#include "backbones/backbone.h"
#include "backbones/precision.h"
#include "backbones/single_scan.h"
#include "bench/bench_args.h"
#include "bench/measure.h"
#include "limoe/config/config.h"
#include "limoe/data/nuscenes_reader.h"
#include "limoe/io/process_setup.h"
#include "limoe/io/runtime.h"
#include "stages/sms/sms_task.h"

namespace fs = std::filesystem;

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }



// The paper-size nets of configs/_base_/models (nuScenes range view), as SMS parts.
limoe::stages::SmsConfig paper_config(const std::vector<std::string>& use) {
  limoe::stages::SmsConfig cfg;
  const std::vector<std::pair<std::string, std::string>> files{
      {"range", "frnet.json"}, {"voxel", "minkunet34.json"}, {"point", "spvcnn34.json"}};
  for (const auto& [name, file] : files) {
    if (std::find(use.begin(), use.end(), name) == use.end()) continue;
    const auto j = limoe::config::load_config((fs::path(LIMOE_SOURCE_DIR) / "configs/_base_/models" / file).string());
    limoe::stages::PartConfig p;
    p.name = name;
    p.backbone = j.at("model").at("backbone");
    p.loss = name;
    cfg.nets.push_back(p);
  }
  cfg.moe = limoe::stages::MoELayerOptions(1, static_cast<int64_t>(cfg.nets.size()));
  return cfg;
}

}  // namespace

int run(int argc, char** argv) {
  int threads = 2, reps = 5;
  int64_t classes = 16;
  std::string use_list = "range,voxel,point", precision = "fp32";
  fs::path fixtures = LIMOE_FIXTURES_DIR;
  const auto stop = limoe::bench::parse_bench_args(
      argc, argv,
      {{"--threads", [&](const std::string& v) { threads = std::stoi(v); }},
       {"--reps", [&](const std::string& v) { reps = std::stoi(v); }},
       {"--classes", [&](const std::string& v) { classes = std::stoll(v); }},
       {"--nets", [&](const std::string& v) { use_list = v; }},
       {"--fixtures", [&](const std::string& v) { fixtures = v; }},
       {"--precision", [&](const std::string& v) { precision = v; }}},
      "usage: bench_sms [--threads 2] [--reps 5] [--classes 16] [--nets range,voxel,point] [--fixtures DIR] "
      "[--precision fp32|bf16|both]");
  if (stop) return *stop;
  std::vector<std::string> use;
  for (size_t s = 0; s <= use_list.size();) {
    const size_t e = std::min(use_list.find(',', s), use_list.size());
    if (e > s) use.push_back(use_list.substr(s, e - s));
    s = e + 1;
  }
  // "both": the fp32 model, then the same model with every net folded and cast to bf16.
  const std::vector<limoe::backbones::Precision> precisions =
      limoe::bench::precisions_from_flag(precision, "bench_sms");
  limoe::io::configure_threads(threads);
  torch::manual_seed(0);
  fs::path scan_path;
  for (const auto& e : fs::directory_iterator(fixtures / "mmdet3d/demo/data/nuscenes")) {
    const std::string n = e.path().filename().string();
    if (n.find("LIDAR_TOP") != std::string::npos && n.size() > 8 && n.substr(n.size() - 8) == ".pcd.bin") scan_path = e.path();
  }
  if (scan_path.empty()) {
    std::cerr << "bench_sms: no *LIDAR_TOP*.pcd.bin under " << fixtures << "/mmdet3d/demo/data/nuscenes\n";
    return 1;
  }
  const limoe::data::Scan scan = limoe::data::read_nuscenes_pcd_bin(scan_path.string());
  const double rss_start = limoe::bench::status_mib("VmRSS");
  const limoe::stages::SmsConfig cfg = paper_config(use);
  limoe::stages::SmsModelImpl model(cfg, classes, /*load_weights=*/false);
  model.eval();
  const double rss_model = limoe::bench::status_mib("VmRSS");
  int64_t params = limoe::backbones::count_parameters(model);
  std::printf("SMS inference, paper size: nets");
  for (size_t i = 0; i < cfg.nets.size(); ++i)
    std::printf(" %s=%s (%.3f M)", cfg.nets[i].name.c_str(), model.nets[i]->type_name().c_str(),
                limoe::backbones::count_parameters(*model.nets[i]) / 1e6);
  std::printf(", MoE %lld; total %.3f M parameters (%lld), %lld classes\n",
              static_cast<long long>(limoe::backbones::count_parameters(*model.moe)), params / 1e6,
              static_cast<long long>(params), static_cast<long long>(classes));
  std::printf("scan %s: %lld points; threads %d; %d timed runs after 1 warm-up\n", scan_path.filename().c_str(),
              static_cast<long long>(scan.num_points()), threads, reps);

  torch::NoGradGuard no_grad;
  const limoe::backbones::BackboneInput in = limoe::backbones::single_scan_input(scan.points);
  auto run = [&](std::vector<double>* per_net) {
    std::vector<torch::Tensor> logits;
    for (size_t i = 0; i < model.nets.size(); ++i) {
      const auto t0 = Clock::now();
      logits.push_back(model.nets[i]->forward(in).logits);
      if (per_net) (*per_net)[i] += seconds_since(t0);
    }
    const auto t0 = Clock::now();
    const auto mix = model.moe->forward(logits);
    const torch::Tensor pred = mix.fused.argmax(1);
    if (per_net) per_net->back() += seconds_since(t0);
    return pred;
  };
  std::printf("| what | precision | value |\n|---|---|---|\n");
  double fp32_median = 0;
  torch::Tensor fp32_pred;
  for (const limoe::backbones::Precision prec : precisions) {
    for (auto& net : model.nets) limoe::backbones::apply_precision(*net, prec, "bench_sms");
    const char* pn = limoe::backbones::precision_name(prec);
    run(nullptr);  // warm-up
    limoe::bench::clear_peak();
    std::vector<double> times, per_net(model.nets.size() + 1, 0.0);
    torch::Tensor pred;
    for (int r = 0; r < reps; ++r) {
      const auto t0 = Clock::now();
      pred = run(&per_net);
      times.push_back(seconds_since(t0));
      if (pred.size(0) != scan.num_points()) throw std::runtime_error("bench_sms: prediction size mismatch");
    }
    std::sort(times.begin(), times.end());
    const double median = times[times.size() / 2];
    double mean = 0;
    for (double t : times) mean += t / static_cast<double>(times.size());
    std::printf("| scans/s (median run) | %s | %.3f |\n", pn, 1.0 / median);
    std::printf("| ms per scan: median / mean / min / max | %s | %.0f / %.0f / %.0f / %.0f |\n", pn, median * 1e3,
                mean * 1e3, times.front() * 1e3, times.back() * 1e3);
    for (size_t i = 0; i < model.nets.size(); ++i)
      std::printf("| ms in %s (mean) | %s | %.0f |\n", cfg.nets[i].name.c_str(), pn, per_net[i] / reps * 1e3);
    std::printf("| ms in MoE + argmax (mean) | %s | %.2f |\n", pn, per_net.back() / reps * 1e3);
    std::printf("| peak RSS during the timed runs (MiB, VmHWM) | %s | %.0f |\n", pn, limoe::bench::status_mib("VmHWM"));
    if (prec == limoe::backbones::Precision::kFloat32) {
      fp32_median = median;
      fp32_pred = pred;
    } else if (fp32_median > 0) {
      // Random weights: the agreement of untrained nets, a stress test rather than the accuracy
      // figure (tests/backbones/test_precision.cc and docs/benchmarks.md "BF16" have those).
      const double agree = pred.eq(fp32_pred).to(torch::kDouble).mean().item<double>();
      std::printf("| speed-up bf16 over fp32 (median) | | %.2f |\n", fp32_median / median);
      std::printf("| argmax agreement bf16 vs fp32 (untrained weights) | | %.2f %% |\n", 100.0 * agree);
    }
    std::fflush(stdout);
  }
  std::printf("| RSS before the model / with the model (MiB) | fp32 | %.0f / %.0f |\n", rss_start, rss_model);
  std::printf("| paper (GPU): parameters / FPS | | 85.8 M / 8.3 |\n");
  return 0;
}

int main(int argc, char** argv) {
  limoe::io::prepare_process(argv);
  // A missing fixture or a bad argument is a message and exit 1, not an abort.
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "bench_sms: error: " << e.what() << "\n";
    return 1;
  }
}
