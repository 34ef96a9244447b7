// The TTA wrapper of an exported module: TorchScript source generated per view, the same
// arithmetic as stages/eval/tta.cc (x·c − y·s, x·s + y·c after the y flip), summed in view order.
#include "stages/export/export_tta.h"

#include <torch/csrc/jit/serialization/import.h>

#include <nlohmann/json.hpp>

#include <sstream>
#include <stdexcept>

#include "stages/eval/tta.h"
#include "stages/export/export_model.h"
#include "stages/export/script_writer.h"

namespace limoe::stages {

torch::jit::Module wrap_with_tta(const torch::jit::Module& single, int64_t n) {
  const std::vector<TtaView> views = tta_views(n);
  if (n == 1) return single;
  nlohmann::json meta = export_metadata(single);
  torch::jit::Module m(c10::QualifiedName("__torch__.limoe.export.TtaSegmentor"));
  m.register_module("single_view", single);
  std::ostringstream src;
  src << "def forward(self, points: Tensor) -> Tensor:\n"
      // The identity view first: the single view's own input checks run before any slicing.
      << "    scores = torch.softmax(self.single_view.forward(points), 1)\n"
      << "    x = points.select(1, 0)\n"
      << "    y = points.select(1, 1)\n"
      << "    y_flipped = torch.neg(y)\n";
  nlohmann::json names = nlohmann::json::array();
  for (size_t k = 0; k < views.size(); ++k) {
    names.push_back(views[k].name());
    if (k == 0) continue;  // identity, done above
    const auto [c, s] = views[k].cos_sin();
    const std::string yv = views[k].flip_y ? "y_flipped" : "y";
    src << "    view = points.clone()\n"
        << "    view.select(1, 0).copy_(x * " << script_float(c) << " - " << yv << " * " << script_float(s) << ")\n"
        << "    view.select(1, 1).copy_(x * " << script_float(s) << " + " << yv << " * " << script_float(c) << ")\n"
        << "    scores = scores + torch.softmax(self.single_view.forward(view), 1)\n";
  }
  src << "    return scores\n";
  try {
    m.define(src.str(), make_ops_resolver());
  } catch (const std::exception& e) {
    throw std::runtime_error(std::string("export --tta: the generated TorchScript does not compile: ") + e.what());
  }
  meta["tta"] = n;
  meta["tta_views"] = names;
  meta["output"] = "Tensor[N, num_classes] float32: the sum over " + std::to_string(n) +
                   " TTA views of softmax scores (argmax = prediction), in the input's point order";
  m.register_attribute("num_classes", c10::IntType::get(), single.attr("num_classes"));
  m.register_attribute("class_names", c10::ListType::ofStrings(), single.attr("class_names"));
  m.register_attribute("library_version", c10::StringType::get(), single.attr("library_version"));
  m.register_attribute("limoe_metadata", c10::StringType::get(), meta.dump());
  m.eval();
  return m;
}

void bake_tta_into_export(const std::string& path, int64_t n) {
  if (n == 1) return;
  torch::jit::Module single;
  try {
    single = torch::jit::load(path);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": cannot read the exported model back to add TTA: " + e.what());
  }
  save_exported(wrap_with_tta(single, n), path);
}

}  // namespace limoe::stages
