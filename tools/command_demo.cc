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
#include "limoe/io/resources.h"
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

// The shipped synthetic-world config `stem` (configs/<stem>.json, found like every shipped file:
// $LIMOE_CONFIG_DIR, the source tree, the installed share/limoe/configs), resolved, with `patch`
// merged on top. The demo's patches hold only its sizes (steps, scans, seed) and its paths (data,
// checkpoints, caches): every model and method setting comes from the config, one source for both.
json shipped_config(const std::string& stem, const json& patch) {
  const std::string file =
      io::find_resource_file(io::resource_dirs("", "LIMOE_CONFIG_DIR"), {stem + ".json"}, "the demo's config " + stem + ".json");
  json cfg = config::load_config(file);
  config::merge_into(cfg, patch);
  return cfg;
}

// The demo's sizes of a training run: `steps` steps (the schedule's length), one loader worker,
// the demo's seed, only the last checkpoint.
json run_size(int64_t steps, uint64_t seed) {
  return {{"train",
           {{"max_steps", steps}, {"num_workers", 1}, {"seed", seed}, {"log_every", 10},
            {"checkpoint", {{"every", 0}, {"at_end", true}, {"keep_last", 1}}}}}};
}

// "range-voxel" -> "range + voxel" (the progress lines).
std::string spelled_out(const std::string& views) {
  std::string out;
  for (const char c : views) out += c == '-' ? std::string(" + ") : std::string(1, c);
  return out;
}

json patched(json a, const json& b) {
  config::merge_into(a, b);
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
  const std::string sp_cache = (fs::path(a.out) / "superpixels").string();
  // The demo's data: its own world; the stages' other data settings (cameras, images) are the configs'.
  // Stage 1 and CML read no validation data (pretrain ignores data.val, CML has none).
  const json data_pre = {{"data", {{"train", {{"root", train}}}}}};
  auto data_down = [&](double percent) {
    return json{{"data", {{"train", {{"root", train}, {"percent", percent}}}, {"val", {{"root", val}}}}}};
  };
  auto init_path = [&](const std::string& run) { return json{{"path", p.ckpt(run)}}; };

  // ---- the image teacher (stand-in for ImageNet / DINOv2 weights)
  p.run("pretrain2d", "pretrain-2d: the small image encoder on the synthetic masks", Kind::kPretrain2d,
        shipped_config("pretrain-2d_smallcnn_tiny_synthetic",
                       patched(patched(data_pre, {{"data", {{"val", nullptr}}}}), run_size(z.steps_2d, a.seed))));

  // ---- stage 1
  for (const auto& net : nets) {
    json patch = patched(data_pre, run_size(z.steps_s1, a.seed));
    patch["pretrain"] = {{"superpixel_cache", sp_cache}};
    patch["init_from"] = init_path("pretrain2d");
    p.run("pretrain_" + net, "stage 1 (image-to-LiDAR) of " + net, Kind::kPretrain,
          shipped_config("pretrain_" + net + "-tiny_slidr-tiny_synthetic", patch));
  }

  // ---- CML: a student per view with the experts `use` (all three, or a pair in the ablation).
  const std::map<std::string, std::string> pair_suffix = {{"range-voxel-point", ""},
                                                          {"voxel-point", "-voxel-point"},
                                                          {"range-voxel", "-range-voxel"},
                                                          {"range-point", "-range-point"}};
  auto cml = [&](const std::string& name, const std::string& net, const std::string& use) {
    json patch = patched(data_pre, run_size(z.steps_cml, a.seed));
    patch["cml"] = {{"superpixel_cache", sp_cache}};
    for (const auto& expert : nets) patch["model"]["experts"][view.at(expert)]["init_from"] = init_path("pretrain_" + expert);
    patch["model"]["student"]["init_from"] = init_path("pretrain_" + net);
    const std::string experts_text = spelled_out(use);
    p.run(name, "CML: " + net + " student, " + experts_text + " experts (MoE)", Kind::kCml,
          shipped_config("cml_" + net + "-tiny_moe-tiny" + pair_suffix.at(use) + "_synthetic", patch));
  };
  for (const auto& net : {std::string("minkunet34"), std::string("frnet"), std::string("spvcnn34")})
    cml("cml_" + net, net, "range-voxel-point");

  // ---- downstream: linear probing and fine-tuning from random init, stage 1 or CML
  // The whole init_from of a downstream run (replacing the config's: `_delete_`), null for random
  // init: the key maps of the shipped piece configs/_base_/init/from-<init>-backbone.json (the same
  // the probe and fine-tuning configs compose) and the checkpoint of `run`.
  auto init_of = [&](const std::string& init, const std::string& run) -> json {
    if (init == "random") return nullptr;
    json piece = shipped_config("_base_/init/from-" + init + "-backbone", json::object());
    piece["path"] = p.ckpt(run);
    piece["_delete_"] = true;  // set after loading: merged into the piece it would replace the piece itself
    return piece;
  };
  auto run_of = [](const std::string& init, const std::string& net) {
    return (init == "stage1" ? "pretrain_" : "cml_") + net;
  };
  const std::map<std::string, std::string> init_label = {{"random", "random init"}, {"stage1", "stage 1"}, {"cml", "CML"}};
  json lp = json::object(), ft = json::object();
  auto probe = [&](const std::string& net, const std::string& init) {
    json patch = patched(data_down(z.lp_percent), run_size(z.steps_lp, a.seed));
    patch["init_from"] = init_of(init, run_of(init, net));
    lp[net][init] = p.run("lp_" + net + "_" + init, "linear probing of " + net + " (" + init_label.at(init) + ")",
                          Kind::kProbe, shipped_config("probe_" + net + "-tiny_linear-tiny_synthetic", patch));
  };
  for (const auto& init : {"random", "stage1", "cml"}) probe("minkunet34", init);
  if (z.all_nets_lp)
    for (const auto& net : {std::string("frnet"), std::string("spvcnn34")})
      for (const auto& init : {"random", "stage1"}) probe(net, init);

  std::ostringstream pct;
  pct << z.percent;
  auto finetune = [&](const std::string& name, const std::string& what, const json& init_from) {
    json patch = patched(data_down(z.percent), run_size(z.steps_ft, a.seed));
    patch["init_from"] = init_from;
    return p.run(name, "fine-tuning minkunet34 at " + pct.str() + " % labels (" + what + ")", Kind::kFinetune,
                 shipped_config("finetune_minkunet34-tiny_1pct-tiny_synthetic", patch));
  };
  for (const auto& init : {"random", "stage1", "cml"})
    ft[init] = finetune("ft_minkunet34_" + std::string(init), init_label.at(init), init_of(init, run_of(init, "minkunet34")));

  // An SMS run over the nets `use` (a "range-voxel-point" name), each from its all-experts CML student.
  const std::map<std::string, std::string> sms_stem = {
      {"range-voxel-point", "sms_frnet-minkunet34-spvcnn34-tiny_moe-tiny-1pct_synthetic"},
      {"voxel-point", "sms_minkunet34-spvcnn34-tiny_moe-tiny-1pct_synthetic"},
      {"range-voxel", "sms_frnet-minkunet34-tiny_moe-tiny-1pct_synthetic"},
      {"range-point", "sms_frnet-spvcnn34-tiny_moe-tiny-1pct_synthetic"}};
  auto sms_run = [&](const std::string& name, const std::string& use) {
    json patch = patched(data_down(z.percent), run_size(z.steps_sms, a.seed));
    for (const auto& net : nets) patch["model"]["nets"][view.at(net)]["init_from"] = init_path("cml_" + net);
    const std::string nets_text = spelled_out(use);
    return p.run(name, "SMS: " + nets_text + " nets from their CML students at " + pct.str() + " % labels", Kind::kSms,
                 shipped_config(sms_stem.at(use), patch));
  };
  const json sms = sms_run("sms", "range-voxel-point");

  // ---- expert-subset ablation (--ablation): CML with each pair of experts (MinkUNet student,
  // fine-tuned alone) and SMS with each pair of nets.
  json ablation = json::object();
  if (a.ablation) {
    for (const std::string pair : {"voxel-point", "range-voxel", "range-point"}) {
      cml("cml_minkunet34_" + pair, "minkunet34", pair);
      ablation["cml"][pair] = finetune("ft_minkunet34_cml_" + pair, "CML with " + pair + " experts",
                                       init_of("cml", "cml_minkunet34_" + pair));
      ablation["sms"][pair] = sms_run("sms_" + pair, pair);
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
