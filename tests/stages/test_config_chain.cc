// The paper-size configs chain (docs/real_datasets.md §2): every init_from of a shipped nuScenes /
// SemanticKITTI config names the last checkpoint of a config of the stage before it, and running
// them in chain order (stage 1 -> CML -> SMS / fine-tuning / probing) at tiny width on the
// synthetic world, one step each, loads every such checkpoint with the config's own maps.
#include <torch/torch.h>

#include <algorithm>
#include <filesystem>
#include <map>
#include <set>
#include <string>
#include <vector>

#include "limoe/config/config.h"
#include "stages/registry.h"
#include "tests/stages/pretrain_fixtures.h"
#include "tests/stages/test_cml_fixtures.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {
namespace fs = std::filesystem;

struct ChainConfig {
  std::string stem;   // file name without .json = its default work folder under work_dirs/
  std::string stage;  // the registered stage its name starts with
  nlohmann::json cfg; // resolved
};

// Position in the chain: the image teacher, stage 1, then CML, then the labelled stages.
int chain_rank(const std::string& stage) {
  if (stage == "pretrain-2d") return -1;
  if (stage == "pretrain") return 0;
  if (stage == "cml") return 1;
  return 2;
}

// The stages whose checkpoints a stage may start from.
std::set<std::string> producers_of(const std::string& stage) {
  if (stage == "pretrain") return {"pretrain-2d"};
  if (stage == "cml") return {"pretrain"};
  if (stage == "sms") return {"cml"};
  if (stage == "finetune" || stage == "probe") return {"pretrain", "cml"};
  return {};
}

std::string stage_of_file(const std::string& file) {
  std::string best;
  for (const auto& s : limoe::stages::registered_stages())
    if (file.rfind(s.name + "_", 0) == 0 && s.name.size() > best.size()) best = s.name;
  return best;
}

// The top-level configs of configs/, the paper-size ones or the synthetic-world ones, in chain order.
std::vector<ChainConfig> shipped_configs(bool synthetic) {
  std::vector<ChainConfig> v;
  for (const auto& e : fs::directory_iterator(limoe::test::source_path("configs"))) {
    const std::string file = e.path().filename().string();
    if (!e.is_regular_file() || e.path().extension() != ".json" ||
        (file.find("synthetic") != std::string::npos) != synthetic)
      continue;
    ChainConfig c;
    c.stem = e.path().stem().string();
    c.stage = stage_of_file(file);
    c.cfg = limoe::config::resolve_config(e.path().string(), {});
    v.push_back(std::move(c));
  }
  std::sort(v.begin(), v.end(), [](const ChainConfig& a, const ChainConfig& b) {
    return std::make_pair(chain_rank(a.stage), a.stem) < std::make_pair(chain_rank(b.stage), b.stem);
  });
  return v;
}

const std::vector<ChainConfig>& paper_configs() {
  static const std::vector<ChainConfig> all = shipped_configs(false);
  return all;
}

// The synthetic-world configs: the demo's (configs/README.md) and the tiny variants beside them.
const std::vector<ChainConfig>& synthetic_configs() {
  static const std::vector<ChainConfig> all = shipped_configs(true);
  return all;
}

// Every "init_from" object below `j` with its JSON path.
void collect_init_from(nlohmann::json& j, const std::string& path, std::vector<std::pair<std::string, nlohmann::json*>>& out) {
  if (!j.is_object()) return;
  for (auto it = j.begin(); it != j.end(); ++it) {
    const std::string p = path.empty() ? it.key() : path + "." + it.key();
    if (it.key() == "init_from" && it.value().is_object()) out.emplace_back(p, &it.value());
    else collect_init_from(it.value(), p, out);
  }
}

const std::string kWorkDirsPrefix = "work_dirs/", kLastCkptSuffix = "/checkpoints/last.ckpt";

// The config stem an init_from path names ("" when it is not work_dirs/<stem>/checkpoints/last.ckpt).
std::string producer_stem(const std::string& path) {
  if (path.rfind(kWorkDirsPrefix, 0) != 0 || path.size() <= kWorkDirsPrefix.size() + kLastCkptSuffix.size() ||
      path.compare(path.size() - kLastCkptSuffix.size(), kLastCkptSuffix.size(), kLastCkptSuffix) != 0)
    return "";
  return path.substr(kWorkDirsPrefix.size(), path.size() - kWorkDirsPrefix.size() - kLastCkptSuffix.size());
}

// Tiny widths on every backbone by type (the same for a net in every stage, so checkpoints load).
void shrink_backbones(nlohmann::json& j) {
  if (!j.is_object()) return;
  for (auto it = j.begin(); it != j.end(); ++it) {
    nlohmann::json& v = it.value();
    if (it.key() == "backbone" && v.is_object() && v.contains("type")) {
      const std::string type = v["type"];
      if (type == "frnet") {
        v["width"] = 0.25;
        v["stage_blocks"] = {1, 1, 1, 1};
        v["range"]["height"] = 32;  // the synthetic world's 32 beams x 120 azimuth steps
        v["range"]["width"] = 120;
      } else {
        v["width"] = 0.25;
        v["encoder_blocks"] = {1, 1, 1, 1};
        v["decoder_blocks"] = {1, 1, 1, 1};
      }
    } else {
      shrink_backbones(v);
    }
  }
}

// The config at tiny width on the synthetic world, one step, work_dirs/ moved under `root`.
nlohmann::json tiny_run_config(nlohmann::json c, const fs::path& root) {
  shrink_backbones(c);
  if (c["model"].contains("image_encoder")) c["model"]["image_encoder"] = limoe::test::tiny_image_encoder();
  for (const char* part : {"train", "val"}) {
    if (!c["data"].contains(part) || c["data"][part].is_null()) continue;
    nlohmann::json d = {{"root", limoe::test::mixture_dataset().string()}, {"label_map", "synthetic"}, {"max_scans", 2}};
    for (const char* keep : {"cameras", "load_images", "sweeps"})
      if (c["data"][part].contains(keep)) d[keep] = c["data"][part][keep];
    c["data"][part] = d;
  }
  for (const char* s : {"pretrain", "cml"}) {
    if (!c.contains(s)) continue;
    c[s]["image"]["height"] = 112;
    c[s]["image"]["width"] = 224;
    c[s]["superpixels"] = {{"num_segments", 40}};
    c[s]["superpixel_cache"] = "";
  }
  c["train"]["epochs"] = 1;
  c["train"]["max_steps"] = 1;
  c["train"]["batch_size"] = 2;
  c["train"]["num_workers"] = 0;
  c["train"]["prefetch"] = 1;
  c["train"]["checkpoint"] = {{"every", 0}, {"at_end", true}, {"keep_last", 1}};
  std::vector<std::pair<std::string, nlohmann::json*>> inits;
  collect_init_from(c, "", inits);
  for (auto& [p, init] : inits) {
    const std::string stem = producer_stem((*init)["path"].get<std::string>());
    if (!stem.empty()) (*init)["path"] = (root / "work_dirs" / stem / "checkpoints" / "last.ckpt").string();
  }
  return c;
}

// Every init_from of `configs` names the last checkpoint of a config among them of a stage before.
void check_links(const std::vector<ChainConfig>& configs, const std::string& first_stage, int min_links) {
  std::map<std::string, std::string> stage_of;
  for (const auto& c : configs) stage_of[c.stem] = c.stage;
  int links = 0;
  for (const auto& c0 : configs) {
    nlohmann::json cfg = c0.cfg;
    std::vector<std::pair<std::string, nlohmann::json*>> inits;
    collect_init_from(cfg, "", inits);
    // The first stage starts from a teacher file only; every later stage loads an earlier one.
    if (c0.stage == first_stage) CHECK(inits.empty());
    for (auto& [p, init] : inits) {
      const std::string path = init->value("path", "");
      INFO(c0.stem << ": " << p << ".path = " << path);
      const std::string stem = producer_stem(path);
      REQUIRE(!stem.empty());
      REQUIRE(stage_of.count(stem) == 1);  // a shipped config writes that folder
      CHECK(producers_of(c0.stage).count(stage_of[stem]) == 1);
      ++links;
    }
  }
  CHECK(links >= min_links);
}

// Runs `configs` in chain order at tiny width, one step each, under <scratch>/<name>/work_dirs.
void run_chain(const std::vector<ChainConfig>& configs, const std::string& name) {
  const fs::path root = limoe::test::scratch_dir(name);
  fs::remove_all(root / "work_dirs");
  std::set<std::string> written;
  for (const auto& c0 : configs) {
    INFO(c0.stem);
    nlohmann::json c = tiny_run_config(c0.cfg, root);
    std::vector<std::pair<std::string, nlohmann::json*>> inits;
    collect_init_from(c, "", inits);
    for (auto& [p, init] : inits) CHECK(fs::exists((*init)["path"].get<std::string>()));
    torch::manual_seed(0);
    const fs::path dir = root / "work_dirs" / c0.stem;
    REQUIRE_NOTHROW(limoe::stages::run_stage(c0.stage, c, c0.stem + ".json", limoe::test::quiet_run(dir, c)));
    CHECK(fs::exists(dir / "checkpoints" / "last.ckpt"));
    written.insert(c0.stem);
  }
  CHECK(written.size() == configs.size());
}

}  // namespace

TEST_CASE("shipped configs: every init_from names the last checkpoint of a config of the stage before",
          "[configs][chain]") {
  REQUIRE(paper_configs().size() >= 40);
  check_links(paper_configs(), "pretrain", 60);
  REQUIRE(synthetic_configs().size() >= 25);
  check_links(synthetic_configs(), "pretrain-2d", 40);
}

TEST_CASE("paper configs run in chain order at tiny width, one step each, loading what the stage before wrote",
          "[configs][chain][slow]") {
  run_chain(paper_configs(), "config_chain");
}

TEST_CASE("synthetic-world configs (the demo's) run in chain order, one step each, loading what the stage before wrote",
          "[configs][chain][slow]") {
  run_chain(synthetic_configs(), "config_chain_synthetic");
}
