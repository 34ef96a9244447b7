// Checkpoint files: round trip of every field, atomic replacement, clear errors for truncated,
// corrupt and foreign files, optimizer state fit; init_from prefix maps and strict key reports.
#include <filesystem>
#include <fstream>

#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint.h"
#include "stages/engine/init_from.h"
#include "stages/engine/optimizer.h"
#include "tests/stages/checkpoint_bytes.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace {

namespace fs = std::filesystem;
using limoe::stages::Checkpoint;
using limoe::stages::init_from;
using limoe::stages::InitFromConfig;
using limoe::stages::is_checkpoint_file;
using limoe::stages::load_checkpoint;
using limoe::stages::load_module_state;
using limoe::stages::load_optimizer_state;
using limoe::stages::module_state;
using limoe::stages::optimizer_state;
using limoe::stages::read_model_weights;
using limoe::stages::save_checkpoint;
using limoe::stages::torch_rng_state;
using limoe::test::checkpoint_envelope;

struct SrcNetImpl : torch::nn::Module {
  SrcNetImpl() {
    encoder = register_module("encoder", torch::nn::Linear(3, 4));
    norm = register_module("norm", torch::nn::BatchNorm1d(4));
    head = register_module("head", torch::nn::Linear(4, 2));
  }
  torch::nn::Linear encoder{nullptr}, head{nullptr};
  torch::nn::BatchNorm1d norm{nullptr};
};
TORCH_MODULE(SrcNet);

struct DstNetImpl : torch::nn::Module {
  DstNetImpl(int classes = 5) {
    backbone = register_module("backbone", torch::nn::Linear(3, 4));
    norm = register_module("norm", torch::nn::BatchNorm1d(4));
    classifier = register_module("classifier", torch::nn::Linear(4, classes));
  }
  torch::nn::Linear backbone{nullptr}, classifier{nullptr};
  torch::nn::BatchNorm1d norm{nullptr};
};
TORCH_MODULE(DstNet);

Checkpoint sample_checkpoint(torch::nn::Module& model, torch::optim::Optimizer& opt) {
  Checkpoint c;
  c.step = 123;
  c.epoch = 4;
  c.config = R"({"train": {"seed": 3}})";
  c.model = module_state(model);
  c.optimizer = optimizer_state(opt);
  c.scheduler = {{"type", "onecycle"}, {"total_steps", 1000}};
  c.torch_rng = {torch_rng_state(), torch_rng_state()};
  c.rng_state = {1, 2, 3, 0xffffffffffffffffULL};
  c.data_seed = 0x8000000000000001ULL;
  c.extra = {{"elapsed_s", 1.5}};
  return c;
}

// A SrcNet and its AdamW with their sample_checkpoint saved at `path`: what the error and
// init_from tests read back.
struct SavedSrcNet {
  explicit SavedSrcNet(std::string file) : path(std::move(file)) { save_checkpoint(path, sample); }
  SrcNet net;
  torch::optim::AdamW opt{net->parameters(), torch::optim::AdamWOptions(0.01)};
  Checkpoint sample = sample_checkpoint(*net, opt);
  std::string path;
};

void write_bytes(const fs::path& p, const std::string& s) {
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(s.data(), static_cast<std::streamsize>(s.size()));
}

// `bytes` with the 4-byte length in front of the pickled string `text` set to 2^30: a pickle that
// claims a gigabyte-long string (what made LibTorch's unpickler allocate for minutes).
std::string with_huge_string_length(std::string bytes, const std::string& text) {
  const size_t at = bytes.find(text);
  REQUIRE(at != std::string::npos);
  REQUIRE(at >= 5);
  REQUIRE(bytes[at - 5] == 'X');  // BINUNICODE
  bytes.replace(at - 4, 4, std::string("\x00\x00\x00\x40", 4));
  return bytes;
}

}  // namespace

TEST_CASE("Checkpoint round trip keeps every field bit for bit", "[stages][checkpoint]") {
  const auto dir = limoe::test::scratch_dir("ckpt_roundtrip");
  SrcNet net;
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(0.01));
  auto loss = net->head(net->norm(net->encoder(torch::randn({5, 3})))).pow(2).sum();
  loss.backward();
  opt.step();
  const auto c = sample_checkpoint(*net, opt);
  const std::string path = (dir / "a.ckpt").string();
  save_checkpoint(path, c);
  // Atomic write leaves no temporary file beside it.
  for (const auto& e : fs::directory_iterator(dir)) CHECK(e.path().filename() == "a.ckpt");
  CHECK(is_checkpoint_file(path));

  const auto r = load_checkpoint(path);
  CHECK(r.step == 123);
  CHECK(r.epoch == 4);
  CHECK(r.config == c.config);
  CHECK(r.scheduler == c.scheduler);
  CHECK(r.extra == c.extra);
  CHECK(r.rng_state == c.rng_state);
  CHECK(r.data_seed == c.data_seed);
  CHECK(r.optimizer == c.optimizer);
  REQUIRE(r.torch_rng.size() == 2);
  CHECK(r.torch_rng[0].equal(c.torch_rng[0]));
  REQUIRE(r.model.size() == c.model.size());
  for (size_t i = 0; i < r.model.size(); ++i) {
    INFO(c.model[i].first);
    CHECK(r.model[i].first == c.model[i].first);
    CHECK(r.model[i].second.equal(c.model[i].second));
  }
  // norm.num_batches_tracked (int64 buffer) survives with its dtype.
  bool saw_counter = false;
  for (const auto& [k, t] : r.model)
    if (k == "norm.num_batches_tracked") saw_counter = t.scalar_type() == torch::kInt64 && t.item<int64_t>() == 1;
  CHECK(saw_counter);

  // Loading into a fresh model and optimizer restores the state: the next step matches.
  SrcNet net2;
  torch::optim::AdamW opt2(net2->parameters(), torch::optim::AdamWOptions(0.01));
  load_module_state(*net2, r.model, path);
  load_optimizer_state(opt2, r.optimizer, path);
  const auto x = torch::randn({5, 3});
  auto one_step = [&](SrcNet& n, torch::optim::AdamW& o) {
    o.zero_grad();
    n->head(n->norm(n->encoder(x))).pow(2).sum().backward();
    o.step();
  };
  one_step(net, opt);
  one_step(net2, opt2);
  CHECK(net->head->weight.equal(net2->head->weight));
  CHECK(net->encoder->bias.equal(net2->encoder->bias));

  // Saving again over the same path replaces it completely.
  auto c2 = c;
  c2.step = 124;
  save_checkpoint(path, c2);
  CHECK(load_checkpoint(path).step == 124);
}

TEST_CASE("Truncated, corrupt and foreign checkpoints give errors naming the file", "[stages][checkpoint][errors]") {
  const auto dir = limoe::test::scratch_dir("ckpt_errors");
  const SavedSrcNet src((dir / "good.ckpt").string());
  const std::string bytes = limoe::io::read_file(src.path);

  const auto trunc = dir / "trunc.ckpt";
  write_bytes(trunc, bytes.substr(0, bytes.size() / 2));
  CHECK_THROWS_WITH(load_checkpoint(trunc.string()),
                    Catch::Contains(trunc.string()) && Catch::Contains("truncated checkpoint"));
  write_bytes(trunc, bytes.substr(0, 20));
  CHECK_THROWS_WITH(load_checkpoint(trunc.string()), Catch::Contains("truncated") && Catch::Contains("header"));

  const auto corrupt = dir / "corrupt.ckpt";
  std::string flipped = bytes;
  flipped[flipped.size() / 2] ^= 0x10;
  write_bytes(corrupt, flipped);
  CHECK_THROWS_WITH(load_checkpoint(corrupt.string()),
                    Catch::Contains(corrupt.string()) && Catch::Contains("checksum mismatch"));
  write_bytes(corrupt, bytes + "junk");
  CHECK_THROWS_WITH(load_checkpoint(corrupt.string()), Catch::Contains("bytes after the payload"));

  const auto foreign = dir / "foreign.pt";
  torch::save(src.net, foreign.string());
  CHECK_THROWS_WITH(load_checkpoint(foreign.string()),
                    Catch::Contains(foreign.string()) && Catch::Contains("not a LiMoE checkpoint") &&
                        Catch::Contains("plain torch archive"));
  const auto empty = dir / "empty.ckpt";
  write_bytes(empty, "");
  CHECK_THROWS_WITH(load_checkpoint(empty.string()), Catch::Contains("empty file"));
  CHECK_THROWS_WITH(load_checkpoint((dir / "missing.ckpt").string()), Catch::Contains("missing.ckpt"));
}

TEST_CASE("A checkpoint whose checksum matches but whose pickle lies is refused before LibTorch reads it",
          "[stages][checkpoint][errors]") {
  const auto dir = limoe::test::scratch_dir("ckpt_lying_pickle");
  SavedSrcNet src((dir / "good.ckpt").string());
  const std::string& good = src.path;
  const Checkpoint& sample = src.sample;
  const std::string bytes = limoe::io::read_file(good);
  REQUIRE(checkpoint_envelope(bytes.substr(32)) == bytes);  // the envelope above is the real one

  const auto lying = dir / "lying.ckpt";
  write_bytes(lying, checkpoint_envelope(with_huge_string_length(bytes.substr(32), sample.config)));
  CHECK_THROWS_WITH(load_checkpoint(lying.string()),
                    Catch::StartsWith(lying.string() + ": malformed torch archive: data.pkl offset ") &&
                        Catch::Contains("(BINUNICODE)") && Catch::Contains("string of 1073741824 bytes"));
  // The same archive outside the envelope, as init_from reads plain torch archives.
  const auto plain = dir / "lying.pt";
  write_bytes(plain, with_huge_string_length(bytes.substr(32), sample.config));
  CHECK_THROWS_WITH(read_model_weights(plain.string()),
                    Catch::StartsWith(plain.string() + ": malformed torch archive: data.pkl") &&
                        Catch::Contains("string of 1073741824 bytes"));
  // The optimizer state is a torch archive of its own inside the checkpoint.
  CHECK_THROWS_WITH(load_optimizer_state(src.opt, sample.optimizer.substr(0, sample.optimizer.size() / 2), good),
                    Catch::StartsWith(good + " (optimizer state): malformed torch archive: "));
  CHECK(load_checkpoint(good).step == 123);
}

TEST_CASE("Model and optimizer state that do not fit are reported, not loaded", "[stages][checkpoint][errors]") {
  SrcNet src;
  DstNet dst;
  CHECK_THROWS_WITH(load_module_state(*dst, module_state(*src), "x.ckpt"),
                    Catch::Contains("x.ckpt: model state does not fit") && Catch::Contains("missing keys: backbone.weight") &&
                        Catch::Contains("unexpected keys: encoder.weight"));
  torch::optim::AdamW one(src->parameters(), torch::optim::AdamWOptions(0.01));
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(std::vector<torch::Tensor>{src->encoder->weight});
  groups.emplace_back(std::vector<torch::Tensor>{src->head->weight});
  torch::optim::AdamW two(std::move(groups), torch::optim::AdamWOptions(0.01));
  CHECK_THROWS_WITH(load_optimizer_state(two, optimizer_state(one), "y.ckpt"),
                    Catch::Contains("y.ckpt: optimizer state does not fit"));
  // Same group sizes but a parameter of another shape: torch would load it; our check refuses.
  src->head(src->norm(src->encoder(torch::randn({4, 3})))).sum().backward();
  one.step();
  std::vector<torch::Tensor> same_count = src->parameters();
  same_count[0] = torch::zeros({7}, torch::requires_grad());
  torch::optim::AdamW reshaped(same_count, torch::optim::AdamWOptions(0.01));
  CHECK_THROWS_WITH(load_optimizer_state(reshaped, optimizer_state(one), "z.ckpt"),
                    Catch::Contains("z.ckpt") && Catch::Contains("moment of shape"));
}

TEST_CASE("init_from maps prefixes and loads the weights", "[stages][checkpoint][init_from]") {
  const auto dir = limoe::test::scratch_dir("init_from");
  const SavedSrcNet saved((dir / "stage1.ckpt").string());
  const SrcNet& src = saved.net;
  const std::string& path = saved.path;

  nlohmann::json j = {{"path", path},
                      {"map", {{"encoder.", "backbone."}, {"norm.", "norm."}, {"head.", nullptr}}},
                      {"allow_missing", {"classifier."}}};
  auto cfg = InitFromConfig::read(limoe::config::ConfigObject(j, "init_from", "cfg.json"));
  DstNet dst;
  const auto before = dst->classifier->weight.clone();
  const auto report = init_from(*dst, cfg);
  CHECK(dst->backbone->weight.equal(src->encoder->weight));
  CHECK(dst->backbone->bias.equal(src->encoder->bias));
  CHECK(dst->norm->running_var.equal(src->norm->running_var));
  CHECK(dst->classifier->weight.equal(before));
  CHECK(report.loaded.size() == 2 + 5);  // backbone w/b + norm w/b/mean/var/count
  CHECK(report.dropped == std::vector<std::string>{"head.weight", "head.bias"});
  CHECK(report.allowed_missing == std::vector<std::string>{"classifier.weight", "classifier.bias"});
  CHECK(report.missing.empty());
  CHECK(report.unexpected.empty());
}

TEST_CASE("init_from strictness: missing and unexpected keys are errors naming the file and keys",
          "[stages][checkpoint][init_from][errors]") {
  const auto dir = limoe::test::scratch_dir("init_from_strict");
  const SavedSrcNet saved((dir / "stage1.ckpt").string());
  const SrcNet& src = saved.net;
  const std::string& path = saved.path;
  DstNet dst;
  const auto untouched = dst->backbone->weight.clone();

  InitFromConfig cfg;
  cfg.path = path;
  cfg.map = {{"encoder.", std::string("backbone.")}, {"norm.", std::string("norm.")}};
  // head.* has no map entry (unexpected), classifier.* is never filled (missing).
  CHECK_THROWS_WITH(init_from(*dst, cfg), Catch::Contains(path) && Catch::Contains("missing keys") &&
                                              Catch::Contains("classifier.weight") &&
                                              Catch::Contains("unexpected keys") && Catch::Contains("head.bias"));
  CHECK(dst->backbone->weight.equal(untouched));  // nothing copied on error

  // Non-strict: loads what fits and reports the rest.
  cfg.strict = false;
  const auto report = init_from(*dst, cfg);
  CHECK(dst->backbone->weight.equal(src->encoder->weight));
  CHECK(report.missing == std::vector<std::string>{"classifier.weight", "classifier.bias"});
  CHECK(report.unexpected == std::vector<std::string>{"head.weight", "head.bias"});

  // A shape mismatch is an error even when not strict.
  cfg.map.push_back({"head.", std::string("classifier.")});
  DstNet five(5);
  CHECK_THROWS_WITH(init_from(*five, cfg), Catch::Contains("shape mismatch") &&
                                               Catch::Contains("head.weight -> classifier.weight"));
  // Config errors name the JSON path.
  nlohmann::json bad = {{"path", path}, {"map", {{"a.", 3}}}};
  CHECK_THROWS_WITH(InitFromConfig::read(limoe::config::ConfigObject(bad, "init_from", "cfg.json")),
                    Catch::Contains("cfg.json: init_from.map"));
  nlohmann::json typo = {{"path", path}, {"allow_mising", {"x"}}};
  CHECK_THROWS_WITH(InitFromConfig::read(limoe::config::ConfigObject(typo, "init_from", "cfg.json")),
                    Catch::Contains("init_from.allow_mising: unknown key"));
}

TEST_CASE("init_from reads a plain torch archive written by torch::save", "[stages][checkpoint][init_from]") {
  const auto dir = limoe::test::scratch_dir("init_from_archive");
  SrcNet src;
  const std::string path = (dir / "weights.pt").string();
  torch::save(src, path);
  const auto weights = read_model_weights(path);
  std::set<std::string> names;
  for (const auto& [k, t] : weights) names.insert(k);
  CHECK(names.count("encoder.weight") == 1);
  CHECK(names.count("norm.running_mean") == 1);
  CHECK(names.count("head.bias") == 1);
  SrcNet copy;
  InitFromConfig cfg;
  cfg.path = path;
  const auto report = init_from(*copy, cfg);
  CHECK(report.missing.empty());
  CHECK(copy->head->weight.equal(src->head->weight));
  write_bytes(dir / "text.pt", "hello world");
  CHECK_THROWS_WITH(read_model_weights((dir / "text.pt").string()),
                    Catch::Contains("text.pt: neither a LiMoE checkpoint nor a torch archive"));
}
