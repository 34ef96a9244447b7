// Checkpoints read by our own archive reader (stages/engine/checkpoint_reader.h,
// optimizer_state.h), checked against LibTorch's InputArchive and Optimizer::load on the same
// trusted bytes the current writer produced: every field equal; the TorchScript code/ entries are
// never read; mutated, truncated and mistyped payloads give one error naming the file and field.
#include <torch/torch.h>

#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <set>
#include <sstream>

#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint.h"
#include "stages/engine/init_from.h"
#include "tests/stages/checkpoint_bytes.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

namespace ckpt_reader_tests {

namespace fs = std::filesystem;
using limoe::stages::Checkpoint;
using limoe::test::checkpoint_envelope;
using limoe::test::zip_entry_span;

struct TwoLayerImpl : torch::nn::Module {
  TwoLayerImpl() {
    first = register_module("first", torch::nn::Linear(3, 5));
    norm = register_module("norm", torch::nn::BatchNorm1d(5));
    last = register_module("last", torch::nn::Linear(5, 2));
  }
  torch::Tensor forward(const torch::Tensor& x) { return last(norm(first(x)).relu()); }
  torch::nn::Linear first{nullptr}, last{nullptr};
  torch::nn::BatchNorm1d norm{nullptr};
};
TORCH_MODULE(TwoLayer);

// AdamW over two groups ("first." alone, the rest) with their own lr and weight decay.
std::unique_ptr<torch::optim::AdamW> two_group_adamw(TwoLayer& net, bool amsgrad = false) {
  std::vector<torch::Tensor> first, rest;
  for (const auto& p : net->named_parameters()) (p.key().rfind("first.", 0) == 0 ? first : rest).push_back(p.value());
  std::vector<torch::optim::OptimizerParamGroup> groups;
  groups.emplace_back(first, std::make_unique<torch::optim::AdamWOptions>(
                                 torch::optim::AdamWOptions(0.03).weight_decay(0.1).amsgrad(amsgrad)));
  groups.emplace_back(rest, std::make_unique<torch::optim::AdamWOptions>(
                                torch::optim::AdamWOptions(0.01).betas({0.8, 0.99}).eps(1e-6).amsgrad(amsgrad)));
  return std::make_unique<torch::optim::AdamW>(std::move(groups), torch::optim::AdamWOptions(0.01));
}

void train_steps(TwoLayer& net, torch::optim::AdamW& opt, int steps, uint64_t seed) {
  torch::Generator gen = at::detail::createCPUGenerator(seed);
  for (int s = 0; s < steps; ++s) {
    opt.zero_grad();
    net->forward(torch::randn({6, 3}, gen)).pow(2).sum().backward();
    opt.step();
  }
}

Checkpoint full_checkpoint(TwoLayer& net, torch::optim::AdamW& opt) {
  Checkpoint c;
  c.step = 77;
  c.epoch = 3;
  c.config = R"({"a": [1, 2.5, "x"], "b": {"c": null}})";
  c.model = limoe::stages::module_state(*net);
  c.optimizer = limoe::stages::optimizer_state(opt);
  c.scheduler = {{"type", "onecycle"}, {"total_steps", 400}, {"max_lrs", {0.03, 0.01}}};
  c.extra = {{"elapsed_s", 2.25}, {"note", "r\xc3\xa9sum\xc3\xa9"}};
  c.torch_rng.push_back(limoe::stages::torch_rng_state());
  torch::randn({3});
  c.torch_rng.push_back(limoe::stages::torch_rng_state());
  c.rng_state = {5, 0, 0xffffffffffffffffULL, 0x8000000000000000ULL};
  c.data_seed = 0xfffffffffffffffdULL;
  return c;
}

void write_file(const fs::path& p, const std::string& bytes) {
  std::ofstream(p, std::ios::binary | std::ios::trunc).write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
}

// The message load_checkpoint ends with ("no error" when it loads); any exception other than
// std::runtime_error fails the test.
std::string load_error(const fs::path& p) {
  try {
    limoe::stages::load_checkpoint(p.string());
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "no error";
}

// Every byte of the entries under <top>/code/ (the TorchScript source and its debug pickles)
// replaced by `fill`; the zip's CRCs are left as they were.
std::string with_garbage_code(std::string zip, char fill) {
  size_t count = 0;
  for (const auto& name : limoe::test::zip_entry_names(zip)) {
    if (name.find("/code/") == std::string::npos) continue;
    const auto span = zip_entry_span(zip, name);
    zip.replace(span.offset, span.size, std::string(span.size, fill));
    ++count;
  }
  REQUIRE(count >= 2);
  return zip;
}

void check_same_tensor(const torch::Tensor& a, const torch::Tensor& b) {
  REQUIRE(a.defined());
  REQUIRE(b.defined());
  CHECK(a.scalar_type() == b.scalar_type());
  CHECK(a.sizes() == b.sizes());
  CHECK(a.equal(b));
}

// Every field of `got` equals `want`, bit for bit.
void check_same_checkpoint(const Checkpoint& got, const Checkpoint& want) {
  CHECK(got.step == want.step);
  CHECK(got.epoch == want.epoch);
  CHECK(got.config == want.config);
  CHECK(got.scheduler == want.scheduler);
  CHECK(got.extra == want.extra);
  CHECK(got.optimizer == want.optimizer);
  CHECK(got.rng_state == want.rng_state);
  CHECK(got.data_seed == want.data_seed);
  REQUIRE(got.torch_rng.size() == want.torch_rng.size());
  for (size_t i = 0; i < got.torch_rng.size(); ++i) check_same_tensor(got.torch_rng[i], want.torch_rng[i]);
  REQUIRE(got.model.size() == want.model.size());
  for (size_t i = 0; i < got.model.size(); ++i) {
    INFO(want.model[i].first);
    CHECK(got.model[i].first == want.model[i].first);
    check_same_tensor(got.model[i].second, want.model[i].second);
  }
}

// What LibTorch's InputArchive reads from the payload save_checkpoint wrote (trusted bytes):
// the independent reference for our reader.
Checkpoint read_with_libtorch(const std::string& payload) {
  torch::serialize::InputArchive archive;
  archive.load_from(payload.data(), payload.size());
  Checkpoint c;
  c10::IValue v;
  archive.read("step", v);
  c.step = v.toInt();
  archive.read("epoch", v);
  c.epoch = v.toInt();
  archive.read("config", v);
  c.config = v.toStringRef();
  archive.read("model", v);
  for (const auto& e : v.toGenericDict()) c.model.emplace_back(e.key().toStringRef(), e.value().toTensor());
  torch::Tensor opt;
  archive.read("optimizer", opt, /*is_buffer=*/true);
  c.optimizer.assign(reinterpret_cast<const char*>(opt.data_ptr<uint8_t>()), static_cast<size_t>(opt.numel()));
  archive.read("scheduler", v);
  c.scheduler = nlohmann::json::parse(v.toStringRef());
  archive.read("extra", v);
  c.extra = nlohmann::json::parse(v.toStringRef());
  archive.read("torch_rng", v);
  for (const auto& r : v.toTensorList()) c.torch_rng.push_back(r);
  torch::Tensor rng;
  archive.read("rng_state", rng, /*is_buffer=*/true);
  std::memcpy(c.rng_state.data(), rng.data_ptr<int64_t>(), sizeof(c.rng_state));
  archive.read("data_seed", v);
  const int64_t bits = v.toInt();
  std::memcpy(&c.data_seed, &bits, 8);
  return c;
}

// A payload in save_checkpoint's layout with one field replaced (`replace`) or left out (`omit`).
std::string payload_with(const Checkpoint& c, const std::map<std::string, c10::IValue>& replace,
                         const std::set<std::string>& omit = {}) {
  torch::serialize::OutputArchive archive;
  auto write = [&](const std::string& key, const c10::IValue& value, bool buffer = false) {
    if (omit.count(key)) return;
    auto it = replace.find(key);
    const c10::IValue& v = it == replace.end() ? value : it->second;
    if (v.isTensor()) {
      archive.write(key, v.toTensor(), buffer);
    } else {
      archive.write(key, v);
    }
  };
  write("format", c10::IValue(int64_t{1}));
  write("step", c10::IValue(c.step));
  write("epoch", c10::IValue(c.epoch));
  write("config", c10::IValue(c.config));
  c10::Dict<std::string, at::Tensor> model;
  for (const auto& [name, t] : c.model) model.insert(name, t);
  write("model", c10::IValue(model));
  auto opt = torch::empty({static_cast<int64_t>(c.optimizer.size())}, torch::kUInt8);
  std::memcpy(opt.data_ptr<uint8_t>(), c.optimizer.data(), c.optimizer.size());
  write("optimizer", opt, true);
  write("scheduler", c10::IValue(c.scheduler.dump()));
  write("extra", c10::IValue(c.extra.dump()));
  c10::List<at::Tensor> rngs;
  for (const auto& r : c.torch_rng) rngs.push_back(r);
  write("torch_rng", c10::IValue(rngs));
  write("rng_state", torch::tensor({1, 2, 3, 4}, torch::kInt64), true);
  write("data_seed", c10::IValue(int64_t{9}));
  std::ostringstream os;
  archive.save_to(os);
  return os.str();
}

// The state torch keeps for `p` in `opt`, as AdamWParamState.
const torch::optim::AdamWParamState& adamw_state(torch::optim::AdamW& opt, const torch::Tensor& p) {
  auto it = opt.state().find(c10::guts::to_string(p.unsafeGetTensorImpl()));
  REQUIRE(it != opt.state().end());
  return static_cast<const torch::optim::AdamWParamState&>(*it->second);
}

// A model trained `steps` steps, its checkpoint as written and saved at <scratch>/<file>, and the
// payload (the torch archive after the 32-byte header).
struct SavedCheckpoint {
  TwoLayer net;
  std::unique_ptr<torch::optim::AdamW> opt;
  Checkpoint written;
  fs::path path;
  std::string payload;
};
SavedCheckpoint saved_checkpoint(const std::string& scratch, const std::string& file, int steps, uint64_t seed) {
  SavedCheckpoint s;
  s.opt = two_group_adamw(s.net);
  train_steps(s.net, *s.opt, steps, seed);
  s.written = full_checkpoint(s.net, *s.opt);
  s.path = limoe::test::scratch_dir(scratch) / file;
  limoe::stages::save_checkpoint(s.path.string(), s.written);  // the writer every existing checkpoint came from
  s.payload = limoe::io::read_file(s.path.string()).substr(32);
  return s;
}

TEST_CASE("our reader gives every checkpoint field LibTorch's InputArchive reads from the same file",
          "[stages][checkpoint][reader]") {
  const SavedCheckpoint s = saved_checkpoint("ckpt_reader_compat", "old_writer.ckpt", 2, 11);
  const Checkpoint ours = limoe::stages::load_checkpoint(s.path.string());
  check_same_checkpoint(ours, s.written);
  check_same_checkpoint(ours, read_with_libtorch(s.payload));
  // Each tensor has a storage of its own (a copy), not a view into the file's bytes.
  CHECK(ours.model.front().second.storage().nbytes() == static_cast<size_t>(ours.model.front().second.nbytes()));
}

TEST_CASE("a checkpoint whose TorchScript code/ entries are garbage loads: they are never read",
          "[stages][checkpoint][reader]") {
  // fuzz_checkpoint's finding (docs/reliability.md section 8): one changed byte of the deflated
  // code/__torch__.py crashed LibTorch's TorchScript type parser inside InputArchive.
  SavedCheckpoint s = saved_checkpoint("ckpt_reader_code", "garbled_code.ckpt", 1, 12);
  auto& [net, opt, written, path, payload] = s;
  write_file(path, checkpoint_envelope(with_garbage_code(payload, 'x')));
  const Checkpoint ours = limoe::stages::load_checkpoint(path.string());
  check_same_checkpoint(ours, written);

  // The optimizer archive inside has code/ entries of its own.
  const std::string garbled_opt = with_garbage_code(written.optimizer, '\x01');
  REQUIRE(garbled_opt != written.optimizer);
  TwoLayer copy;
  limoe::stages::load_module_state(*copy, written.model, path.string());
  auto restored = two_group_adamw(copy);
  limoe::stages::load_optimizer_state(*restored, garbled_opt, path.string());
  CHECK(adamw_state(*restored, copy->last->weight).exp_avg().equal(adamw_state(*opt, net->last->weight).exp_avg()));

  // init_from reads torch::save(module) archives the same way.
  const auto plain = path.parent_path() / "garbled_code.pt";
  std::ostringstream os;
  torch::save(net, os);
  write_file(plain, with_garbage_code(os.str(), 'y'));
  const auto weights = limoe::stages::read_model_weights(plain.string());
  const auto state = limoe::stages::module_state(*net);
  REQUIRE(weights.size() == state.size());
  std::map<std::string, torch::Tensor> by_name(weights.begin(), weights.end());
  for (const auto& [k, t] : state) {
    INFO(k);
    REQUIRE(by_name.count(k) == 1);
    check_same_tensor(by_name[k], t);
  }
}

TEST_CASE("every truncation and byte flip of a checksummed checkpoint payload loads or names the file",
          "[stages][checkpoint][reader][errors]") {
  const SavedCheckpoint s = saved_checkpoint("ckpt_reader_flips", "mutated.ckpt", 0, 13);
  const auto& path = s.path;
  const auto& payload = s.payload;
  const auto pkl = zip_entry_span(payload, "archive/data.pkl");
  size_t refused = 0, loaded = 0;
  auto check_one = [&](const std::string& mutated) {
    write_file(path, checkpoint_envelope(mutated));
    const std::string e = load_error(path);
    if (e == "no error") {
      ++loaded;
      return;
    }
    ++refused;
    INFO(e);
    CHECK(e.rfind(path.string() + ": ", 0) == 0);
    CHECK(e.find('\n') == std::string::npos);
  };
  for (size_t n = 0; n < payload.size(); n += 1 + payload.size() / 150) check_one(payload.substr(0, n));
  // Every byte of data.pkl (the pickle our VM runs), flipped.
  for (size_t i = pkl.offset; i < pkl.offset + pkl.size; ++i) {
    std::string m = payload;
    m[i] = static_cast<char>(m[i] ^ 0xFF);
    check_one(m);
  }
  // Many flips only change text (a key, the config) and load; many others break the pickle.
  CHECK(refused > 100);
  CHECK(loaded + refused > pkl.size);
}

TEST_CASE("checkpoint fields of the wrong kind, shape or value are refused naming the file and the field",
          "[stages][checkpoint][reader][errors]") {
  const auto dir = limoe::test::scratch_dir("ckpt_reader_fields");
  TwoLayer net;
  auto opt = two_group_adamw(net);
  const Checkpoint c = full_checkpoint(net, *opt);
  const auto path = dir / "fields.ckpt";
  auto error_for = [&](const std::map<std::string, c10::IValue>& replace, const std::set<std::string>& omit = {}) {
    write_file(path, checkpoint_envelope(payload_with(c, replace, omit)));
    return load_error(path);
  };
  const auto field = [&](const std::string& name) {
    return Catch::StartsWith(path.string() + ": unreadable checkpoint field \"" + name + "\": ");
  };
  CHECK(error_for({}) == "no error");  // the layout above is the writer's
  CHECK_THAT(error_for({{"step", c10::IValue(std::string("abc"))}}), field("step") && Catch::Contains("expected an int, got str 'abc'"));
  CHECK_THAT(error_for({{"epoch", c10::IValue(int64_t{-1})}}), field("epoch") && Catch::Contains("negative"));
  CHECK_THAT(error_for({}, {"model"}), field("model") && Catch::EndsWith("missing"));
  c10::Dict<std::string, std::string> text_model;
  text_model.insert("first.weight", "x");
  CHECK_THAT(error_for({{"model", c10::IValue(text_model)}}),
             field("model") && Catch::Contains("entry 'first.weight' is str 'x', not a tensor"));
  CHECK_THAT(error_for({{"optimizer", c10::IValue(torch::zeros({4}))}}), field("optimizer") && Catch::Contains("Byte"));
  CHECK_THAT(error_for({{"scheduler", c10::IValue(std::string("{\"type\": "))}}),
             field("scheduler") && Catch::Contains("not valid JSON"));
  CHECK_THAT(error_for({{"extra", c10::IValue(std::string("[1, 2]"))}}),
             field("extra") && Catch::Contains("expected a JSON object, got array"));
  c10::List<at::Tensor> float_rngs;
  float_rngs.push_back(torch::zeros({8}));
  CHECK_THAT(error_for({{"torch_rng", c10::IValue(float_rngs)}}),
             field("torch_rng") && Catch::Contains("uint8 generator states"));
  CHECK_THAT(error_for({{"rng_state", c10::IValue(torch::tensor({1, 2, 3}, torch::kInt64))}}),
             field("rng_state") && Catch::Contains("expected 4 Long values"));
  CHECK_THAT(error_for({{"data_seed", c10::IValue(1.5)}}), field("data_seed") && Catch::Contains("got float 1.5"));
  CHECK_THAT(error_for({{"format", c10::IValue(int64_t{2})}}), field("format") && Catch::Contains("version 2"));
  CHECK_THAT(error_for({}, {"config"}), field("config") && Catch::EndsWith("missing"));
}

TEST_CASE("the optimizer state is restored as torch's own Optimizer::load restores it, and steps alike",
          "[stages][checkpoint][reader][optimizer]") {
  for (const bool amsgrad : {false, true}) {
    INFO("amsgrad " << amsgrad);
    TwoLayer net;
    auto opt = two_group_adamw(net, amsgrad);
    train_steps(net, *opt, 3, 21);
    // A schedule moved the lr since the groups were built; LibTorch's load keeps the optimizer's
    // own options (the config's, the schedule's lr), and so does ours.
    static_cast<torch::optim::AdamWOptions&>(opt->param_groups()[0].options()).lr(0.0123);
    const std::string bytes = limoe::stages::optimizer_state(*opt);
    const auto model = limoe::stages::module_state(*net);

    TwoLayer ref_net, our_net;
    limoe::stages::load_module_state(*ref_net, model, "ref");
    limoe::stages::load_module_state(*our_net, model, "ours");
    auto ref = two_group_adamw(ref_net, amsgrad);
    auto ours = two_group_adamw(our_net, amsgrad);
    torch::serialize::InputArchive archive;  // torch's path, on bytes we trust: the reference
    archive.load_from(bytes.data(), bytes.size());
    ref->load(archive);
    limoe::stages::load_optimizer_state(*ours, bytes, "opt.ckpt");

    for (size_t g = 0; g < 2; ++g) {
      const auto& r = static_cast<const torch::optim::AdamWOptions&>(ref->param_groups()[g].options());
      const auto& o = static_cast<const torch::optim::AdamWOptions&>(ours->param_groups()[g].options());
      CHECK(o.lr() == r.lr());
      CHECK(o.betas() == r.betas());
      CHECK(o.eps() == r.eps());
      CHECK(o.weight_decay() == r.weight_decay());
      CHECK(o.amsgrad() == r.amsgrad());
    }
    CHECK(static_cast<const torch::optim::AdamWOptions&>(ours->param_groups()[0].options()).lr() == 0.03);
    opt->param_groups()[0].options().set_lr(0.03);  // the three steps below start alike
    const auto ref_params = ref_net->parameters(), our_params = our_net->parameters();
    for (size_t i = 0; i < our_params.size(); ++i) {
      const auto& r = adamw_state(*ref, ref_params[i]);
      const auto& o = adamw_state(*ours, our_params[i]);
      CHECK(o.step() == r.step());
      CHECK(o.step() == 3);
      check_same_tensor(o.exp_avg(), r.exp_avg());
      check_same_tensor(o.exp_avg_sq(), r.exp_avg_sq());
      CHECK(o.max_exp_avg_sq().defined() == amsgrad);
      if (amsgrad) check_same_tensor(o.max_exp_avg_sq(), r.max_exp_avg_sq());
    }
    // Three more steps on the same batches: the restored copies follow the original bit for bit.
    train_steps(net, *opt, 3, 22);
    train_steps(ref_net, *ref, 3, 22);
    train_steps(our_net, *ours, 3, 22);
    const auto want = net->parameters();
    for (size_t i = 0; i < want.size(); ++i) {
      CHECK(our_params[i].equal(want[i]));
      CHECK(ref_params[i].equal(want[i]));
    }
  }
}

TEST_CASE("optimizer state fields of the wrong kind are refused naming the field, changing nothing",
          "[stages][checkpoint][reader][optimizer][errors]") {
  TwoLayer net;
  auto opt = two_group_adamw(net);
  train_steps(net, *opt, 1, 31);
  const std::string bytes = limoe::stages::optimizer_state(*opt);
  TwoLayer other;
  auto target = two_group_adamw(other);
  const auto field = [](const std::string& name) {
    return Catch::StartsWith("o.ckpt: unreadable optimizer state field \"" + name + "\": ");
  };
  auto error_for = [&](const std::string& b) -> std::string {
    try {
      limoe::stages::load_optimizer_state(*target, b, "o.ckpt");
    } catch (const std::runtime_error& e) {
      return e.what();
    }
    return "no error";
  };
  // Same-length edits inside the stored data.pkl (our reader does not check CRCs, like LibTorch's).
  std::string version = bytes;
  const size_t v = version.find("1.5.0");
  REQUIRE(v != std::string::npos);
  version[v + 2] = '9';
  CHECK_THAT(error_for(version), field("pytorch_version") && Catch::Contains("'1.9.0'"));
  std::string amsgrad = bytes;
  const size_t a = amsgrad.find("amsgrad");
  REQUIRE(a != std::string::npos);
  const size_t f = amsgrad.find('\x89', a);  // NEWFALSE, after a BINPUT
  REQUIRE(f - a <= 10);
  amsgrad[f] = 'N';
  CHECK_THAT(error_for(amsgrad), field("param_groups/param_groups/0/options/amsgrad") &&
                                     Catch::Contains("expected a bool, got None"));
  CHECK_THAT(error_for(bytes.substr(0, bytes.size() - 30)),
             Catch::StartsWith("o.ckpt (optimizer state): malformed torch archive: "));
  TwoLayer third;
  auto with_amsgrad = two_group_adamw(third, /*amsgrad=*/true);
  CHECK_THROWS_WITH(limoe::stages::load_optimizer_state(*with_amsgrad, bytes, "o.ckpt"),
                    Catch::StartsWith("o.ckpt: optimizer state does not fit this optimizer (group 0 uses amsgrad"));
  CHECK(with_amsgrad->state().empty());
  CHECK(target->state().empty());  // nothing was restored by a refused file
  CHECK(error_for(bytes) == "no error");
  CHECK(target->state().size() == other->parameters().size());
}

}  // namespace ckpt_reader_tests
