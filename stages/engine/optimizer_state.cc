// restore_adamw_state: the layout torch::optim::serialize (LibTorch 1.13, torch/optim/serialize.h)
// gives an optimizer archive, read back from the PickleValue tree:
//   root:          pytorch_version "1.5.0", state, param_groups
//   state:         one object per saved parameter, named by the saving process's TensorImpl
//                  address ("0x55d1..."): step (int), exp_avg, exp_avg_sq [, max_exp_avg_sq]
//   param_groups:  "param_groups/size" (int64 scalar tensor), "param_groups/<i>": "params/size",
//                  "params/<j>" (a state name), options: lr, betas (2 floats), eps, weight_decay,
//                  amsgrad
#include "stages/engine/optimizer_state.h"

#include <map>
#include <memory>
#include <set>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "limoe/io/pth/script_object.h"
#include "limoe/io/pth/torch_archive_check.h"

namespace limoe::stages {
namespace {

using io::pth::PickleKind;
using io::pth::PickleValue;
using io::pth::ScriptObject;

// A count saved as an int64 scalar tensor ("param_groups/size", "params/size").
int64_t saved_count(const ScriptObject& obj, const std::string& name, size_t at_most) {
  const at::Tensor& t = obj.tensor(name);
  if (t.scalar_type() != at::kLong || t.numel() != 1) obj.fail(name, "expected one int64, got " + obj.get(name).describe());
  const int64_t n = t.item<int64_t>();
  if (n < 0 || static_cast<uint64_t>(n) > at_most)
    obj.fail(name, std::to_string(n) + " entries, but the object holds " + std::to_string(at_most) + " attributes");
  return n;
}

// One moment tensor of a saved parameter state, checked against the parameter, as a fresh
// contiguous copy: in-place updates must not reach another tensor the file let share its storage.
at::Tensor saved_moment(const ScriptObject& state, const std::string& name, const at::Tensor& param,
                        const std::string& source) {
  const at::Tensor& t = state.tensor(name);
  if (t.scalar_type() != param.scalar_type() || t.sizes() != param.sizes()) {
    std::ostringstream msg;
    msg << source << ": optimizer state does not fit this optimizer (moment of shape " << t.sizes() << " and dtype "
        << t.scalar_type() << " for a parameter of shape " << param.sizes() << " and dtype " << param.scalar_type()
        << ": " << state.path_of(name) << ")";
    throw std::runtime_error(msg.str());
  }
  return t.to(param.device(), /*non_blocking=*/false, /*copy=*/true, at::MemoryFormat::Contiguous);
}

// Per group, per parameter: its saved state (null: none saved).
using RestoredStates = std::vector<std::vector<std::unique_ptr<torch::optim::AdamWParamState>>>;

RestoredStates read_states(const PickleValue& root_value, torch::optim::AdamW& optimizer,
                                       const std::string& source) {
  const ScriptObject root(root_value, "");
  if (root.text("pytorch_version") != "1.5.0")
    root.fail("pytorch_version", "'" + root.text("pytorch_version") + "' (this build reads '1.5.0')");
  const ScriptObject states = root.object("state");
  const ScriptObject groups = root.object("param_groups");
  const int64_t n_groups = saved_count(groups, "param_groups/size", groups.attributes().size());
  auto& live_groups = optimizer.param_groups();
  if (static_cast<size_t>(n_groups) != live_groups.size())
    throw std::runtime_error(source + ": optimizer state does not fit this optimizer (param groups differ: the file has " +
                             std::to_string(n_groups) + ", the optimizer " + std::to_string(live_groups.size()) + ")");
  RestoredStates out(live_groups.size());
  std::set<std::string> used_states;
  for (size_t g = 0; g < live_groups.size(); ++g) {
    const ScriptObject group = groups.object("param_groups/" + std::to_string(g));
    const auto& params = live_groups[g].params();
    const bool amsgrad = static_cast<const torch::optim::AdamWOptions&>(live_groups[g].options()).amsgrad();
    const int64_t n_params = saved_count(group, "params/size", group.attributes().size());
    if (static_cast<size_t>(n_params) != params.size())
      throw std::runtime_error(source + ": optimizer state does not fit this optimizer (param groups differ: group " +
                               std::to_string(g) + " has " + std::to_string(n_params) + " parameters in the file, " +
                               std::to_string(params.size()) + " in the optimizer)");
    for (size_t j = 0; j < params.size(); ++j) {
      const std::string key = group.text("params/" + std::to_string(j));
      if (!states.find(key)) {
        out[g].emplace_back();
        continue;
      }
      if (!used_states.insert(key).second)
        group.fail("params/" + std::to_string(j), "state '" + key + "' is given to two parameters");
      const ScriptObject saved = states.object(key);
      auto s = std::make_unique<torch::optim::AdamWParamState>();
      s->step(saved.integer("step"));
      if (s->step() < 0) saved.fail("step", "negative (" + std::to_string(s->step()) + ")");
      s->exp_avg(saved_moment(saved, "exp_avg", params[j], source));
      s->exp_avg_sq(saved_moment(saved, "exp_avg_sq", params[j], source));
      if (saved.find("max_exp_avg_sq")) s->max_exp_avg_sq(saved_moment(saved, "max_exp_avg_sq", params[j], source));
      // AdamW's step would fail on an amsgrad group without the running maximum.
      if (amsgrad && !s->max_exp_avg_sq().defined())
        throw std::runtime_error(source + ": optimizer state does not fit this optimizer (group " + std::to_string(g) +
                                 " uses amsgrad, the saved state " + saved.path_of("max_exp_avg_sq") + " is missing)");
      out[g].push_back(std::move(s));
    }
    // Read as LibTorch's load reads them (so a file it would refuse is refused), not applied:
    // LibTorch 1.13's AdamW::load keeps the optimizer's own options (the config's; the schedule
    // sets the lr every step), and resuming must stay what it was.
    const ScriptObject opts = group.object("options");
    opts.real("lr");
    opts.real("eps");
    opts.real("weight_decay");
    opts.boolean("amsgrad");
    const PickleValue& betas = opts.get("betas");
    if (betas.kind() != PickleKind::kTuple || betas.items().size() != 2 ||
        betas.items()[0].kind() != PickleKind::kFloat || betas.items()[1].kind() != PickleKind::kFloat)
      opts.fail("betas", "expected two floats, got " + betas.describe());
  }
  return out;
}

}  // namespace

void restore_adamw_state(torch::optim::AdamW& optimizer, const std::string& bytes, const std::string& source) {
  const PickleValue root =
      io::pth::read_torch_archive(bytes.data(), bytes.size(), source + " (optimizer state)").data;
  RestoredStates states;
  try {
    states = read_states(root, optimizer, source);
  } catch (const io::pth::ScriptFieldError& e) {
    throw std::runtime_error(source + ": unreadable optimizer state " +
                             (e.field().empty() ? std::string("archive") : "field \"" + e.field() + "\"") + ": " +
                             e.what());
  }
  // Everything was checked: now the optimizer changes.
  auto& live_groups = optimizer.param_groups();
  for (size_t g = 0; g < live_groups.size(); ++g) {
    const auto& params = live_groups[g].params();
    for (size_t j = 0; j < params.size(); ++j) {
      const std::string key = c10::guts::to_string(params[j].unsafeGetTensorImpl());
      if (states[g][j]) {
        optimizer.state()[key] = std::move(states[g][j]);
      } else {
        optimizer.state().erase(key);
      }
    }
  }
}

}  // namespace limoe::stages
