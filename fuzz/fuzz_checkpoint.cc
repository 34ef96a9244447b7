// Training checkpoints (stages/engine/checkpoint.h): header, checksum, the torch archive in it
// (stages/engine/checkpoint_reader.h) and the optimizer state inside that (optimizer_state.h).
// An input whose first byte is odd is a payload: the target wraps it in a valid header (magic,
// version, length, checksum, as stages/engine/checkpoint.cc writes it), so the fuzzer reaches the
// archive reader behind the checksum; an even first byte means the rest is the whole file, which
// also goes to init_from's reader of plain torch::save(module) archives when it starts with "PK".
// A checkpoint that loads has its optimizer state restored into an AdamW over tensors shaped like
// its floating-point model tensors, taken in order into as many groups of as many parameters as
// the optimizer archive says (what the trainer of a model without float buffers builds), so the
// fuzzer reaches the per-parameter state, not only the group-count check.
#include <cstring>
#include <stdexcept>
#include <string>
#include <vector>

#include "fuzz_support.h"
#include "stages/engine/checkpoint.h"
#include "limoe/io/pth/script_object.h"
#include "limoe/io/pth/torch_archive_check.h"
#include "stages/engine/checkpoint_reader.h"

namespace {

// The file's checksum: FNV-1a over little-endian 64-bit words, then the tail bytes.
uint64_t fnv1a_words(const uint8_t* data, size_t n) {
  uint64_t h = 0xcbf29ce484222325ULL;
  size_t i = 0;
  for (; i + 8 <= n; i += 8) {
    uint64_t w;
    std::memcpy(&w, data + i, 8);
    h = (h ^ w) * 0x100000001b3ULL;
  }
  for (; i < n; ++i) h = (h ^ data[i]) * 0x100000001b3ULL;
  return h;
}

template <typename T>
void append(std::string& s, T v) {
  s.append(reinterpret_cast<const char*>(&v), sizeof(T));
}

// Parameter groups like the ones the optimizer archive `bytes` describes, over zero tensors shaped
// like the floating-point `model` tensors in order; empty when the archive says nothing usable
// (restore_adamw_state then reports the problem itself).
std::vector<torch::optim::OptimizerParamGroup> groups_like(const std::string& bytes,
                                                           const limoe::stages::StateDict& model) {
  std::vector<torch::Tensor> floats;
  for (const auto& [name, t] : model)
    if (t.is_floating_point()) floats.push_back(torch::zeros_like(t).requires_grad_());
  std::vector<torch::optim::OptimizerParamGroup> groups;
  try {
    const auto root = limoe::io::pth::read_torch_archive(bytes.data(), bytes.size(), "optimizer").data;
    const limoe::io::pth::ScriptObject all(root, "");
    const auto saved = all.object("param_groups");
    const int64_t n = saved.tensor("param_groups/size").item<int64_t>();
    size_t next = 0;
    for (int64_t g = 0; g < n && g < 64; ++g) {
      const int64_t size = saved.object("param_groups/" + std::to_string(g)).tensor("params/size").item<int64_t>();
      if (size <= 0 || static_cast<size_t>(size) > floats.size() - next) return {};
      groups.emplace_back(std::vector<torch::Tensor>(floats.begin() + static_cast<std::ptrdiff_t>(next),
                                                     floats.begin() + static_cast<std::ptrdiff_t>(next + size)),
                          std::make_unique<torch::optim::AdamWOptions>(0.01));
      next += static_cast<size_t>(size);
    }
  } catch (const std::exception&) {
    return {};
  }
  if (groups.empty()) groups.emplace_back(floats, std::make_unique<torch::optim::AdamWOptions>(0.01));
  return groups;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  std::string file;
  if (data[0] & 1) {
    file.assign("LIMOECKP", 8);
    append<uint32_t>(file, 1);
    append<uint32_t>(file, 0);
    append<uint64_t>(file, size - 1);
    append<uint64_t>(file, fnv1a_words(data + 1, size - 1));
  }
  file.append(reinterpret_cast<const char*>(data + 1), size - 1);
  const std::string path = limoe::fuzz::write_scratch_file(
      "fuzz.ckpt", reinterpret_cast<const uint8_t*>(file.data()), file.size());
  try {
    limoe::stages::is_checkpoint_file(path);
    const limoe::stages::Checkpoint c = limoe::stages::load_checkpoint(path);
    auto groups = groups_like(c.optimizer, c.model);
    if (!groups.empty() && !groups.front().params().empty()) {
      torch::optim::AdamW optimizer(std::move(groups), torch::optim::AdamWOptions(0.01));
      limoe::stages::load_optimizer_state(optimizer, c.optimizer, path);
    }
  } catch (const std::runtime_error& e) {
    limoe::fuzz::require_names_source(e, path);
  }
  if (!(data[0] & 1) && file.size() >= 2 && file[0] == 'P' && file[1] == 'K') {
    try {
      limoe::stages::read_module_archive(file.data(), file.size(), path);
    } catch (const std::runtime_error& e) {
      limoe::fuzz::require_names_source(e, path);
    }
  }
  return 0;
}
