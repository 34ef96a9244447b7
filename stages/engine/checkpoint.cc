// Checkpoint I/O: a torch archive (zip, written by LibTorch's OutputArchive) inside a small envelope
// whose length and checksum turn a truncated or corrupt file into a clear error; read back by our
// own bounded reader (checkpoint_reader.h), never by LibTorch's.
#include "stages/engine/checkpoint.h"

#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"
#include "stages/engine/checkpoint_reader.h"
#include "stages/engine/key_list.h"
#include "stages/engine/optimizer_state.h"

namespace limoe::stages {
namespace {

constexpr char kMagic[8] = {'L', 'I', 'M', 'O', 'E', 'C', 'K', 'P'};
constexpr uint32_t kVersion = 1;
constexpr size_t kHeaderBytes = 8 + 4 + 4 + 8 + 8;

// FNV-1a over 64-bit words (then the tail bytes): detects truncation and bit flips, and runs at
// memory speed on multi-hundred-MB payloads, unlike the byte-wise form.
uint64_t checksum(const char* data, size_t n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  const uint64_t prime = 0x100000001b3ULL;
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * prime;
  }
  for (; i < n; ++i) h = (h ^ static_cast<unsigned char>(data[i])) * prime;
  return h;
}

template <typename T>
void put(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}
template <typename T>
T get(const std::string& s, size_t off) {
  T v;
  std::memcpy(&v, s.data() + off, sizeof(T));
  return v;
}

torch::Tensor bytes_to_tensor(const std::string& bytes) {
  auto t = torch::empty({static_cast<int64_t>(bytes.size())}, torch::kUInt8);
  if (!bytes.empty()) std::memcpy(t.data_ptr<uint8_t>(), bytes.data(), bytes.size());
  return t;
}

}  // namespace

void save_checkpoint(const std::string& path, const Checkpoint& ckpt) {
  torch::serialize::OutputArchive archive;
  archive.write("format", c10::IValue(static_cast<int64_t>(kVersion)));
  archive.write("step", c10::IValue(ckpt.step));
  archive.write("epoch", c10::IValue(ckpt.epoch));
  archive.write("config", c10::IValue(ckpt.config));
  c10::Dict<std::string, at::Tensor> model;
  for (const auto& [name, t] : ckpt.model) model.insert(name, t.detach().cpu().contiguous());
  archive.write("model", c10::IValue(model));
  archive.write("optimizer", bytes_to_tensor(ckpt.optimizer), /*is_buffer=*/true);
  archive.write("scheduler", c10::IValue(ckpt.scheduler.dump()));
  archive.write("extra", c10::IValue(ckpt.extra.dump()));
  c10::List<at::Tensor> rngs;
  for (const auto& r : ckpt.torch_rng) rngs.push_back(r);
  archive.write("torch_rng", c10::IValue(rngs));
  auto rng = torch::empty({4}, torch::kInt64);
  std::memcpy(rng.data_ptr<int64_t>(), ckpt.rng_state.data(), sizeof(ckpt.rng_state));
  archive.write("rng_state", rng, /*is_buffer=*/true);
  int64_t seed_bits;
  std::memcpy(&seed_bits, &ckpt.data_seed, 8);
  archive.write("data_seed", c10::IValue(seed_bits));

  std::ostringstream payload_stream;
  archive.save_to(payload_stream);
  const std::string payload = payload_stream.str();
  std::string header(kMagic, 8);
  put<uint32_t>(header, kVersion);
  put<uint32_t>(header, 0);
  put<uint64_t>(header, payload.size());
  put<uint64_t>(header, checksum(payload.data(), payload.size()));
  io::write_file_atomically(path, [&](std::ostream& os) {
    os.write(header.data(), static_cast<std::streamsize>(header.size()));
    os.write(payload.data(), static_cast<std::streamsize>(payload.size()));
  });
}

bool is_checkpoint_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  char m[8];
  return in.read(m, 8) && std::memcmp(m, kMagic, 8) == 0;
}

Checkpoint load_checkpoint(const std::string& path) {
  const std::string file = io::read_file(path);
  const bool magic_ok = file.size() >= 8 ? std::memcmp(file.data(), kMagic, 8) == 0
                                         : std::memcmp(file.data(), kMagic, file.size()) == 0 && !file.empty();
  if (!magic_ok) {
    std::string hint = file.size() >= 2 && file[0] == 'P' && file[1] == 'K'
                           ? " (it is a plain torch archive; init_from can read those)"
                           : "";
    throw std::runtime_error(path + ": not a LiMoE checkpoint (bad magic" + (file.empty() ? ", empty file" : "") +
                             ")" + hint);
  }
  if (file.size() < kHeaderBytes)
    throw std::runtime_error(path + ": truncated checkpoint (" + std::to_string(file.size()) +
                             " bytes, the header alone needs " + std::to_string(kHeaderBytes) + ")");
  const auto version = get<uint32_t>(file, 8);
  if (version != kVersion)
    throw std::runtime_error(path + ": checkpoint format version " + std::to_string(version) +
                             " is not supported (this build reads " + std::to_string(kVersion) + ")");
  const auto length = get<uint64_t>(file, 16);
  const auto sum = get<uint64_t>(file, 24);
  const uint64_t have = file.size() - kHeaderBytes;
  if (have < length)
    throw std::runtime_error(path + ": truncated checkpoint (payload has " + std::to_string(have) + " of " +
                             std::to_string(length) + " bytes)");
  if (have > length)
    throw std::runtime_error(path + ": corrupt checkpoint (" + std::to_string(have - length) +
                             " bytes after the payload)");
  const char* payload = file.data() + kHeaderBytes;
  if (checksum(payload, length) != sum)
    throw std::runtime_error(path + ": corrupt checkpoint (checksum mismatch)");
  // The checksum only proves the bytes are the ones written; a file written wrong (or made to
  // match) is read by our own bounded reader, which never compiles the archive's TorchScript.
  return read_checkpoint_payload(payload, length, path, kVersion);
}

StateDict module_state(const torch::nn::Module& module) {
  StateDict out;
  for (const auto& p : module.named_parameters(true)) out.emplace_back(p.key(), p.value().detach().clone());
  for (const auto& b : module.named_buffers(true)) out.emplace_back(b.key(), b.value().detach().clone());
  return out;
}

void load_module_state(torch::nn::Module& module, const StateDict& state, const std::string& source) {
  std::map<std::string, const torch::Tensor*> by_name;
  for (const auto& [k, t] : state) by_name[k] = &t;
  std::vector<std::string> missing, mismatched;
  std::set<std::string> used;
  std::vector<std::pair<torch::Tensor, const torch::Tensor*>> copies;
  auto visit = [&](const std::string& name, const torch::Tensor& target) {
    auto it = by_name.find(name);
    if (it == by_name.end()) {
      missing.push_back(name);
      return;
    }
    used.insert(name);
    if (it->second->sizes() != target.sizes()) {
      std::ostringstream s;
      s << name << " (file " << it->second->sizes() << ", model " << target.sizes() << ")";
      mismatched.push_back(s.str());
      return;
    }
    copies.emplace_back(target, it->second);
  };
  for (const auto& p : module.named_parameters(true)) visit(p.key(), p.value());
  for (const auto& b : module.named_buffers(true)) visit(b.key(), b.value());
  std::vector<std::string> unexpected;
  for (const auto& [k, t] : state)
    if (!used.count(k)) unexpected.push_back(k);
  std::string problems;
  if (!missing.empty()) problems += "; missing keys: " + join_key_list(missing);
  if (!unexpected.empty()) problems += "; unexpected keys: " + join_key_list(unexpected);
  if (!mismatched.empty()) problems += "; shape mismatch: " + join_key_list(mismatched);
  if (!problems.empty())
    throw std::runtime_error(source + ": model state does not fit the model" + problems);
  torch::NoGradGuard no_grad;
  for (auto& [target, src] : copies) target.copy_(*src);
}

std::string optimizer_state(torch::optim::Optimizer& optimizer) {
  torch::serialize::OutputArchive archive;
  optimizer.save(archive);
  std::ostringstream os;
  archive.save_to(os);
  return os.str();
}

void load_optimizer_state(torch::optim::Optimizer& optimizer, const std::string& bytes, const std::string& source) {
  if (bytes.empty()) throw std::runtime_error(source + ": checkpoint holds no optimizer state");
  auto* adamw = dynamic_cast<torch::optim::AdamW*>(&optimizer);
  if (!adamw) throw std::runtime_error(source + ": optimizer state can only be restored into AdamW (optimizer.h)");
  restore_adamw_state(*adamw, bytes, source);
}

torch::Tensor torch_rng_state() {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get_state();
}

void set_torch_rng_state(const torch::Tensor& state, const std::string& source) {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  const auto current = gen.get_state();
  if (!state.defined() || state.scalar_type() != torch::kUInt8 || state.numel() != current.numel())
    throw std::runtime_error(source + ": torch generator state has the wrong size or type");
  gen.set_state(state);
}

}  // namespace limoe::stages
