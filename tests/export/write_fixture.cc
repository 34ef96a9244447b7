// Writes the fixture the export consumers read: tiny SMS (FRNet + MinkUNet + SPVCNN + MoE) and
// single-view (SPVCNN + head) models exported to <dir>/sms.pt and <dir>/single.pt, and
// <dir>/reference.pt, a pickled dict of test scans and the NATIVE models' logits on them.
// Not for: the consumers themselves (consumer.cc, tests/python/test_export.py).
#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <iostream>

#include "backbones/single_scan.h"
#include "limoe/config/config.h"
#include "limoe/data/nuscenes_reader.h"
#include "stages/export/export_model.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"

namespace {

namespace st = limoe::stages;
namespace bb = limoe::backbones;

nlohmann::json tiny_backbone(const std::string& source_dir, const std::string& file) {
  return limoe::config::load_config(source_dir + "/configs/_base_/models/" + file)["model"]["backbone"];
}

// Eval-mode BatchNorm statistics and gates away from their trivial initial values.
void perturb(torch::nn::Module& m) {
  torch::NoGradGuard no_grad;
  for (auto& b : m.named_buffers()) {
    const std::string& k = b.key();
    if (k.find("running_mean") != std::string::npos) b.value().normal_(0, 0.2);
    if (k.find("running_var") != std::string::npos) b.value().uniform_(0.5, 2.0);
  }
  for (auto& p : m.named_parameters()) {
    if (p.value().dim() == 1) p.value().add_(torch::randn_like(p.value()) * 0.2);
    if (p.key().find("w_gate") != std::string::npos) p.value().normal_(0, 0.5);
  }
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 4) {
    std::cerr << "usage: export_write_fixture <out_dir> <source_dir> <nuscenes .pcd.bin>\n";
    return 2;
  }
  try {
    const std::string dir = argv[1], src = argv[2];
    std::filesystem::create_directories(dir);
    torch::manual_seed(2025);
    torch::NoGradGuard no_grad;
    std::vector<at::Tensor> scans;
    scans.push_back(limoe::data::read_nuscenes_pcd_bin(argv[3]).points);
    for (int64_t n : {1, 37, 2000}) {
      at::Tensor p = at::rand({n, 4});
      p.slice(1, 0, 2).mul_(40).sub_(20);
      p.select(1, 2).mul_(5).sub_(2);
      scans.push_back(p);
    }

    st::SmsConfig cfg;
    for (auto [name, file] : std::vector<std::pair<std::string, std::string>>{
             {"range", "frnet-tiny.json"}, {"voxel", "minkunet34-tiny.json"}, {"point", "spvcnn34-tiny.json"}}) {
      st::PartConfig p;
      p.name = name;
      p.backbone = tiny_backbone(src, file);
      cfg.nets.push_back(p);
    }
    cfg.moe = st::MoELayerOptions(1, 3);
    st::SmsModel sms(cfg, 5, false);
    perturb(*sms);
    sms->eval();
    st::SegmentationModel single(tiny_backbone(src, "spvcnn34-tiny.json"), 4);
    perturb(*single);
    single->eval();

    st::ExportInfo info;
    info.stage = "sms";
    info.source = "tests/export/write_fixture.cc";
    info.class_names = {"a", "b", "c", "d", "e"};
    st::save_exported(st::script_sms_model(*sms, info), dir + "/sms.pt");
    info.stage = "finetune";
    info.class_names = {"a", "b", "c", "d"};
    st::save_exported(st::script_segmentation_model(*single, info), dir + "/single.pt");

    c10::Dict<std::string, at::Tensor> ref;
    for (size_t i = 0; i < scans.size(); ++i) {
      const std::string k = std::to_string(i);
      ref.insert("points_" + k, scans[i]);
      std::vector<torch::Tensor> logits;
      for (auto& net : sms->nets) logits.push_back(net->forward(bb::single_scan_input(scans[i])).logits);
      ref.insert("sms_" + k, sms->moe->forward(logits).fused);
      ref.insert("single_" + k, single->head->forward(single->backbone->forward(bb::single_scan_input(scans[i])).point_feats));
    }
    const std::vector<char> bytes = torch::pickle_save(c10::IValue(ref));
    const std::string tmp = dir + "/reference.pt.tmp";
    {
      std::ofstream out(tmp, std::ios::binary);
      out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
      if (!out) throw std::runtime_error(tmp + ": write failed");
    }
    std::filesystem::rename(tmp, dir + "/reference.pt");
    std::cout << "wrote " << dir << "/{sms,single,reference}.pt (" << scans.size() << " scans)\n";
  } catch (const std::exception& e) {
    std::cerr << "export_write_fixture: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
