// `limoe_train demo`: the whole LiMoE pipeline on the built-in synthetic world at tiny width, with
// the baselines of the paper's Table 1, ending in that table (markdown + JSON in --out).
// Steps: generate -> pretrain-2d (the image teacher) -> stage 1 of FRNet, MinkUNet-34, SPVCNN ->
// CML (a student per view, all three experts) -> linear probing (100 % LP subset) and 1 % fine-
// tuning of MinkUNet from random / stage 1 / CML -> SMS of the three CML students at 1 %.
// Each step runs through the same library calls as its subcommand (config structs, Task, Trainer,
// hooks), and is skipped when its run folder says it finished, so a rerun resumes.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>
#include <vector>

#include <nlohmann/json.hpp>

#include "limoe/config/config.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/output_guard.h"
#include "stages/export/export_model.h"
#include "stages/registry.h"
#include "tools/commands.h"
#include "tools/data_commands.h"

namespace limoe::tools {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct DemoArgs {
  std::string out = "work_dirs/demo";
  int64_t scans = 200;
  uint64_t seed = 0;
  bool quick = false;
  bool quiet = false;
  bool ablation = false;
  bool force = false;
};

// Sizes of one demo. The full sizes are chosen so the whole run fits 15 minutes on 2 cores;
// --quick is a smoke run (the tool test), whose numbers mean nothing.
struct DemoSizes {
  int64_t train_scans, val_scans;
  int azimuth_steps;          // LiDAR firings per turn (fewer points per scan than the preset's 1084)
  int64_t steps_2d, steps_s1, steps_cml, steps_lp, steps_ft, steps_sms;
  double percent;             // the "1 %" label fraction of the downstream runs
  double lp_percent;          // linear probing trains on this share of the training scans
  bool all_nets_lp;           // also linear-probe FRNet and SPVCNN (stage 1 vs random)
};

DemoSizes sizes_for(const DemoArgs& a) {
  if (a.quick) return {8, 2, 256, 3, 2, 2, 4, 2, 2, 25.0, 25.0, false};
  return {a.scans, 20, 512, 60, 30, 20, 100, 40, 40, 1.0, 10.0, true};
}

json tiny_backbone(const std::string& net, bool downstream) {
  json b;
  if (net == "frnet") {
    b = {{"type", "frnet"}, {"num_classes", 0}, {"width", 0.25}, {"stage_blocks", {1, 1, 1, 1}}};
  } else {
    b = {{"type", net}, {"width", 0.25}, {"encoder_blocks", {1, 1, 1, 1}}, {"decoder_blocks", {1, 1, 1, 1}}};
    // A slower BN average for the few-label runs (batches of 2 scans).
    if (downstream) b["bn_momentum"] = 0.02;
  }
  return b;
}

json engine(int64_t steps, int64_t batch, double lr, uint64_t seed) {
  return {{"train",
           {{"max_steps", steps}, {"batch_size", batch}, {"num_workers", 1}, {"seed", seed}, {"log_every", 10},
            {"checkpoint", {{"every", 0}, {"at_end", true}, {"keep_last", 1}}}}},
          {"optimizer", {{"type", "adamw"}, {"lr", lr}, {"weight_decay", 0.01}}},
          {"scheduler", {{"type", "onecycle"}, {"pct_start", 0.2}, {"div_factor", 25}, {"final_div_factor", 100}}}};
}

json merged(json a, const json& b) {
  a.update(b);
  return a;
}

enum class Kind { kPretrain2d, kPretrain, kCml, kProbe, kFinetune, kSms };

// One step of the pipeline: runs a stage like its subcommand does and returns its evaluation
// (null for the pretraining stages).
class Pipeline {
 public:
  Pipeline(const DemoArgs& args, int total_steps) : args_(args), total_(total_steps) {
    started_ = std::chrono::steady_clock::now();
  }

  std::string run_dir(const std::string& name) const { return (fs::path(args_.out) / "runs" / name).string(); }
  std::string ckpt(const std::string& name) const { return run_dir(name) + "/checkpoints/last.ckpt"; }
  double elapsed() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  }

  void announce(const std::string& what) {
    ++done_;
    std::cout << "== demo [" << done_ << "/" << total_ << "] " << std::fixed << std::setprecision(0) << elapsed()
              << " s: " << what << std::endl;
  }

  json run(const std::string& name, const std::string& what, Kind kind, const json& cfg) {
    announce(what);
    const fs::path dir = run_dir(name);
    const fs::path marker = dir / "demo_done.json";
    if (fs::exists(marker)) {
      std::ifstream in(marker);
      json j = json::parse(in);
      std::cout << "   (done earlier: " << dir.string() << ")" << std::endl;
      return j.value("eval", json());
    }
    fs::create_directories(dir);
    const auto t0 = std::chrono::steady_clock::now();
    stages::RunOptions opts;
    opts.work_dir = dir.string();
    opts.resolved_config = cfg;
    opts.progress = !args_.quiet;
    const std::string source = (dir / "config.json").string();
    json eval = body(kind, cfg, source, opts);
    json record = {{"seconds", std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count()},
                   {"eval", eval}};
    io::write_text_atomically(marker.string(), record.dump(2) + "\n");
    if (eval.is_object() && eval.contains("miou"))
      std::cout << "   mIoU " << std::setprecision(2) << eval["miou"].get<double>() << " ("
                << std::setprecision(0) << record["seconds"].get<double>() << " s)" << std::endl;
    seconds_[name] = record["seconds"].get<double>();
    return eval;
  }

  const std::map<std::string, double>& seconds() const { return seconds_; }

 private:
  // The same stage functions the subcommands run (stages/registry.h), hooks included.
  static json body(Kind kind, const json& cfg, const std::string& source, const stages::RunOptions& opts) {
    static const std::map<Kind, const char*> names{{Kind::kPretrain2d, "pretrain-2d"}, {Kind::kPretrain, "pretrain"},
                                                   {Kind::kCml, "cml"},           {Kind::kProbe, "probe"},
                                                   {Kind::kFinetune, "finetune"}, {Kind::kSms, "sms"}};
    const json eval = stages::run_stage(names.at(kind), cfg, source, opts);
    // pretrain-2d's pixel mIoU is no segmentation result: the table reads only point mIoU.
    return kind == Kind::kPretrain2d ? json() : eval;
  }

  const DemoArgs& args_;
  int total_;
  int done_ = 0;
  std::chrono::steady_clock::time_point started_;
  std::map<std::string, double> seconds_;
};

std::string fmt(const json& eval) {
  if (!eval.is_object() || !eval.contains("miou")) return "–";
  std::ostringstream s;
  s << std::fixed << std::setprecision(2) << eval["miou"].get<double>();
  return s.str();
}

// The demo's arguments are part of its results: a rerun into the same folder must use the same.
void check_args(const DemoArgs& a, const DemoSizes& z) {
  const fs::path p = fs::path(a.out) / "demo_args.json";
  const json now = {{"scans", z.train_scans}, {"seed", a.seed}, {"quick", a.quick}};
  // A folder without demo_args.json is not a demo's: refuse to mix the demo's data/, runs/ and
  // results into it, as for every output folder (docs/reliability.md section 1).
  io::refuse_foreign_output_folder("--out", a.out, "demo_args.json", "limoe_train demo", a.force);
  if (fs::exists(p)) {
    std::ifstream in(p);
    const json before = json::parse(in, nullptr, /*allow_exceptions=*/false);
    if (before.is_discarded())
      throw std::runtime_error(p.string() + ": not valid JSON (a demo writes it at its start); delete it or give another --out");
    if (before != now)
      throw std::runtime_error(p.string() + ": this folder holds a demo run with other arguments (" + before.dump() +
                               "); give another --out or delete it");
    return;
  }
  fs::create_directories(a.out);
  io::write_text_atomically(p.string(), now.dump(2) + "\n");
}

void run_demo(const DemoArgs& a) {
  const DemoSizes z = sizes_for(a);
  check_args(a, z);
  const std::vector<std::string> nets = {"frnet", "minkunet34", "spvcnn34"};
  const std::map<std::string, std::string> view = {{"frnet", "range"}, {"minkunet34", "voxel"}, {"spvcnn34", "point"}};
  // generate x2, 2d, 3 stage 1, 3 CML, LP (3 or 7), FT 3, SMS, export.
  const int total = 2 + 1 + 3 + 3 + (z.all_nets_lp ? 7 : 3) + 3 + 1 + 1 + (a.ablation ? 9 : 0);
  Pipeline p(a, total);
  const auto wall0 = std::chrono::steady_clock::now();

  // ---- the synthetic world
  const std::string train = (fs::path(a.out) / "data" / "train").string();
  const std::string val = (fs::path(a.out) / "data" / "val").string();
  for (const auto& [dir, n, seed] : {std::tuple{train, z.train_scans, a.seed}, std::tuple{val, z.val_scans, a.seed + 1000}}) {
    p.announce("synthetic world: " + std::to_string(n) + " nuscenes-like scans -> " + dir);
    if (fs::exists(fs::path(dir) / "dataset.json")) continue;
    GenerateArgs g;
    g.out = dir;
    g.scans = n;
    g.seed = seed;
    g.cameras = 1;
    g.azimuth_steps = z.azimuth_steps;
    g.force = true;  // the demo's own folder: a generation killed half-way is simply redone
    std::ostringstream sink;  // the summary is for the generate command; the demo prints its own
    auto* old = std::cout.rdbuf(sink.rdbuf());
    try {
      run_generate(g);
    } catch (...) {
      std::cout.rdbuf(old);
      throw;
    }
    std::cout.rdbuf(old);
  }
  const json data_pre = {{"train", {{"root", train}, {"label_map", "synthetic"}}}};
  const std::string sp_cache = (fs::path(a.out) / "superpixels").string();
  const json image_encoder = {{"type", "small_cnn"}, {"width", 0.5}, {"blocks", 2}, {"feature_dim", 64}};

  // ---- the image teacher (stand-in for ImageNet / DINOv2 weights)
  p.run("pretrain2d", "pretrain-2d: the small image encoder on the synthetic masks", Kind::kPretrain2d,
        merged({{"model", {{"image_encoder", image_encoder}}}, {"data", data_pre}}, engine(z.steps_2d, 4, 0.01, a.seed)));

  // ---- stage 1
  for (const auto& net : nets) {
    json cfg = {{"model", {{"backbone", tiny_backbone(net, false)}, {"image_encoder", image_encoder}, {"embed_dim", 64}}},
                {"data", data_pre},
                {"pretrain", {{"superpixels", {{"num_segments", 150}}}, {"superpixel_cache", sp_cache}}},
                {"init_from",
                 {{"path", p.ckpt("pretrain2d")},
                  {"map", {{"image_encoder.", "image_encoder."}, {"classifier.", nullptr}}},
                  {"allow_missing", {"backbone.", "head_2d.", "head_3d."}}}}};
    p.run("pretrain_" + net, "stage 1 (image-to-LiDAR) of " + net, Kind::kPretrain,
          merged(cfg, engine(z.steps_s1, 4, 0.01, a.seed)));
  }

  // ---- CML: a student per view, all three experts
  const json s1map = {{"backbone.", "backbone."}, {"head_3d.", "head_3d."}, {"head_2d.", nullptr}, {"image_encoder.", nullptr}};
  json experts = json::object();
  for (const auto& net : nets)
    experts[view.at(net)] = {{"backbone", tiny_backbone(net, false)},
                             {"init_from", {{"path", p.ckpt("pretrain_" + net)}, {"map", s1map}}}};
  // A CML run: `net` is the student, `use` the experts mixed.
  auto cml = [&](const std::string& name, const std::string& net, const json& use) {
    std::string experts_text;
    for (const auto& u : use) experts_text += (experts_text.empty() ? "" : " + ") + u.get<std::string>();
    json cfg = {{"model",
                 {{"embed_dim", 64},
                  {"experts", experts},
                  {"use_experts", use},
                  {"student",
                   {{"name", view.at(net)},
                    {"backbone", tiny_backbone(net, false)},
                    {"init_from", {{"path", p.ckpt("pretrain_" + net)}, {"map", s1map}}}}},
                  {"moe", {{"strategy", "moe"}}}}},
                {"data", data_pre},
                {"cml", {{"superpixels", {{"num_segments", 150}}}, {"superpixel_cache", sp_cache}}}};
    p.run(name, "CML: " + net + " student, " + experts_text + " experts (MoE)", Kind::kCml,
          merged(cfg, engine(z.steps_cml, 4, 0.001, a.seed)));
  };
  const json all_views = json::array({"range", "voxel", "point"});
  for (const auto& net : {std::string("minkunet34"), std::string("frnet"), std::string("spvcnn34")})
    cml("cml_" + net, net, all_views);

  // ---- downstream
  auto data_down = [&](double percent) {
    return json{{"train", {{"root", train}, {"label_map", "synthetic"}, {"percent", percent}, {"cameras", json::array({"none"})},
                           {"load_images", false}}},
                {"val", {{"root", val}, {"label_map", "synthetic"}, {"cameras", json::array({"none"})}, {"load_images", false}}}};
  };
  const json cmlmap = {{"student.backbone.", "backbone."}, {"student.head_3d.", nullptr}, {"experts.", nullptr}, {"moe.", nullptr}};
  const json s1map_down = {{"backbone.", "backbone."}, {"head_3d.", nullptr}, {"head_2d.", nullptr}, {"image_encoder.", nullptr}};
  auto init_of = [&](const std::string& init, const std::string& net) -> json {
    if (init == "random") return nullptr;
    if (init == "stage1") return {{"path", p.ckpt("pretrain_" + net)}, {"map", s1map_down}, {"allow_missing", json::array({"head."})}};
    return {{"path", p.ckpt("cml_" + net)}, {"map", cmlmap}, {"allow_missing", json::array({"head."})}};
  };
  const std::map<std::string, std::string> init_label = {{"random", "random init"}, {"stage1", "stage 1"}, {"cml", "CML"}};
  json lp = json::object(), ft = json::object();
  auto probe = [&](const std::string& net, const std::string& init) {
    json cfg = {{"model", {{"backbone", tiny_backbone(net, false)}}},
                {"data", data_down(z.lp_percent)},
                {"probe", {{"loss", {{"ce", 1.0}, {"lovasz", 2.0}}}, {"cache_features", true}}},
                {"init_from", init_of(init, net)}};
    lp[net][init] = p.run("lp_" + net + "_" + init,
                          "linear probing of " + net + " (" + init_label.at(init) + ")", Kind::kProbe,
                          merged(cfg, engine(z.steps_lp, 2, 0.01, a.seed)));
  };
  for (const auto& init : {"random", "stage1", "cml"}) probe("minkunet34", init);
  if (z.all_nets_lp)
    for (const auto& net : {std::string("frnet"), std::string("spvcnn34")})
      for (const auto& init : {"random", "stage1"}) probe(net, init);

  std::ostringstream pct;
  pct << z.percent;
  auto finetune = [&](const std::string& name, const std::string& what, const json& init_from) {
    json e = engine(z.steps_ft, 2, 0.01, a.seed);
    e["optimizer"]["groups"] = json::array({{{"prefix", "backbone."}, {"lr", 0.001}}});
    json cfg = {{"model", {{"backbone", tiny_backbone("minkunet34", true)}}},
                {"data", data_down(z.percent)},
                {"finetune", {{"loss", {{"ce", 1.0}, {"lovasz", 2.0}}}}},
                {"init_from", init_from}};
    return p.run(name, "fine-tuning minkunet34 at " + pct.str() + " % labels (" + what + ")", Kind::kFinetune,
                 merged(cfg, e));
  };
  for (const auto& init : {"random", "stage1", "cml"})
    ft[init] = finetune("ft_minkunet34_" + std::string(init), init_label.at(init), init_of(init, "minkunet34"));

  // An SMS run over the nets `use`, each from its all-experts CML student.
  auto sms_run = [&](const std::string& name, const json& use) {
    json sms_nets = json::object();
    std::string nets_text;
    for (const auto& net : nets) {
      const bool range = net == "frnet";
      sms_nets[view.at(net)] = {
          {"backbone", tiny_backbone(net, true)},
          {"loss", view.at(net)},
          {"init_from",
           {{"path", p.ckpt("cml_" + net)},
            {"map", cmlmap},
            {"allow_missing",
             range ? json::array({"backbone.decode_head.", "backbone.frustum_heads."}) : json::array({"backbone.head."})}}}};
    }
    for (const auto& u : use) nets_text += (nets_text.empty() ? "" : " + ") + u.get<std::string>();
    json sms_cfg = {{"model", {{"nets", sms_nets}, {"use", use}, {"moe", {{"strategy", "moe"}}}}},
                    {"data", data_down(z.percent)},
                    {"sms", {{"backbone_lr", 0.001}}}};
    return p.run(name, "SMS: " + nets_text + " nets from their CML students at " + pct.str() + " % labels", Kind::kSms,
                 merged(sms_cfg, engine(z.steps_sms, 2, 0.01, a.seed)));
  };
  const json sms = sms_run("sms", all_views);

  // ---- expert-subset ablation (--ablation): CML with each pair of experts (MinkUNet student,
  // fine-tuned alone) and SMS with each pair of nets.
  json ablation = json::object();
  if (a.ablation) {
    for (const auto& [pair, use] : {std::pair{std::string("voxel-point"), json::array({"voxel", "point"})},
                                    std::pair{std::string("range-voxel"), json::array({"range", "voxel"})},
                                    std::pair{std::string("range-point"), json::array({"range", "point"})}}) {
      cml("cml_minkunet34_" + pair, "minkunet34", use);
      ablation["cml"][pair] = finetune("ft_minkunet34_cml_" + pair, "CML with " + pair + " experts",
                                       {{"path", p.ckpt("cml_minkunet34_" + pair)}, {"map", cmlmap},
                                        {"allow_missing", json::array({"head."})}});
      ablation["sms"][pair] = sms_run("sms_" + pair, use);
    }
    ablation["cml"]["range-voxel-point"] = ft["cml"];
    ablation["sms"]["range-voxel-point"] = sms;
  }

  // ---- the exported SMS ensemble (TorchScript: forward(points [N, 4]) -> logits [N, C])
  const std::string model_path = (fs::path(a.out) / "model.pt").string();
  p.announce("export: the SMS ensemble as TorchScript -> " + model_path);
  if (!fs::exists(model_path)) stages::export_model(p.ckpt("sms"), model_path);

  // ---- the table
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
  std::ostringstream md;
  md << "# LiMoE demo (synthetic world, tiny nets, seed " << a.seed << ")\n\n"
     << "mIoU (%) on " << z.val_scans << " validation scans. LP: linear probing (frozen backbone, linear head) on "
     << z.lp_percent << " % of the " << z.train_scans << " training scans; " << pct.str()
     << " %: fine-tuning on that fraction of the labels. Backbone: MinkUNet-34 (tiny); + SMS mixes FRNet, "
        "MinkUNet-34 and SPVCNN (each from its CML student).\n\n"
     << "| method | LP | " << pct.str() << " % |\n|---|---|---|\n"
     << "| Random | " << fmt(lp["minkunet34"]["random"]) << " | " << fmt(ft["random"]) << " |\n"
     << "| single view (stage 1) | " << fmt(lp["minkunet34"]["stage1"]) << " | " << fmt(ft["stage1"]) << " |\n"
     << "| + CML | " << fmt(lp["minkunet34"]["cml"]) << " | " << fmt(ft["cml"]) << " |\n"
     << "| + SMS | – | " << fmt(sms) << " |\n";
  if (z.all_nets_lp) {
    md << "\n## Stage 1: linear probing per net\n\n| net | random init | stage 1 |\n|---|---|---|\n";
    for (const auto& net : nets)
      md << "| " << net << " | " << fmt(lp[net]["random"]) << " | " << fmt(lp[net]["stage1"]) << " |\n";
  }
  if (a.ablation) {
    md << "\n## Expert subsets\n\n| experts / nets | CML (MinkUNet student, " << pct.str() << " % fine-tuned) | SMS ("
       << pct.str() << " %) |\n|---|---|---|\n";
    for (const auto& pair : {"voxel-point", "range-voxel", "range-point", "range-voxel-point"})
      md << "| " << pair << " | " << fmt(ablation["cml"][pair]) << " | " << fmt(ablation["sms"][pair]) << " |\n";
  }
  md << "\nWall time " << std::fixed << std::setprecision(0) << wall << " s (" << p.elapsed() << " s with generation).\n";
  json result = {{"seed", a.seed},
                 {"train_scans", z.train_scans},
                 {"val_scans", z.val_scans},
                 {"percent", z.percent},
                 {"lp_percent", z.lp_percent},
                 {"quick", a.quick},
                 {"lp", lp},
                 {"finetune", ft},
                 {"sms", sms},
                 {"ablation", ablation},
                 {"seconds", p.seconds()},
                 {"exported_model", model_path},
                 {"wall_seconds", wall}};
  const std::string md_path = (fs::path(a.out) / "results.md").string();
  const std::string json_path = (fs::path(a.out) / "results.json").string();
  io::write_text_atomically(md_path, md.str());
  io::write_text_atomically(json_path, result.dump(2) + "\n");
  std::cout << "\n" << md.str() << "\nwrote " << md_path << ", " << json_path << ", the exported model "
            << model_path << "; checkpoints in " << (fs::path(a.out) / "runs").string() << "/*/checkpoints\n";
}

}  // namespace

void register_demo_command(CLI::App& app, GlobalOptions& global) {
  auto args = std::make_shared<DemoArgs>();
  CLI::App* d = app.add_subcommand("demo", "The LiMoE pipeline on the built-in synthetic world (tiny nets): "
                                           "stage 1, CML, SMS and the baselines; prints the paper-style table");
  d->add_option("--out,-o", args->out, "Work folder for data, checkpoints and the results table")->capture_default_str();
  d->add_option("--scans", args->scans, "Synthetic training scans to generate")->capture_default_str()->check(CLI::Range(10, 100000));
  d->add_option("--seed", args->seed, "Seed of the world, the pretraining and the downstream runs")->capture_default_str();
  d->add_flag("--quick", args->quick, "Smoke size (seconds; the numbers mean nothing)");
  d->add_flag("--ablation", args->ablation, "Also the expert-subset ablation (CML and SMS with each pair)");
  d->add_flag("--force", args->force, "Use a non-empty --out that holds no earlier demo (files of the same name are replaced)");
  d->add_flag("--quiet,-q", args->quiet, "No progress bars of the training runs (the step lines stay)");
  d->callback([args, &global] { global.action = [args] { run_demo(*args); }; });
}

}  // namespace limoe::tools
