// export_model: checkpoint -> load_segmentor (stages/eval/segmentor.h) -> scripted module -> file.
#include <torch/torch.h>

#include <stdexcept>

#include "stages/eval/precision.h"
#include "stages/eval/segmentor.h"
#include "stages/export/export_model.h"
#include "stages/probe/segmentation_task.h"
#include "stages/sms/sms_task.h"

namespace limoe::stages {

nlohmann::json export_model(const std::string& checkpoint, const std::string& out_path, const std::string& precision) {
  LoadedSegmentor seg = with_precision(load_segmentor(checkpoint), precision, "export");
  ExportInfo info;
  info.precision = seg.precision;
  info.stage = seg.stage;
  info.source = seg.path.empty() ? checkpoint : seg.path;
  info.config = seg.config;
  info.class_names = seg.class_names;
  // An imported head may count the ignore class too (FRNet's last row): the file gives every row.
  for (int64_t c = static_cast<int64_t>(info.class_names.size()); c < seg.head_rows; ++c)
    info.class_names.push_back(c + 1 == seg.head_rows ? "ignore" : "row_" + std::to_string(c));
  torch::jit::Module m;
  try {
    if (auto sms = std::dynamic_pointer_cast<SmsModelImpl>(seg.model)) {
      m = script_sms_model(*sms, info);
    } else if (auto single = std::dynamic_pointer_cast<SegmentationModelImpl>(seg.model)) {
      // An imported upstream net keeps its own classifier, all of its rows (upstream's logits).
      m = single->head ? script_segmentation_model(*single, info) : script_backbone_logits(*single->backbone, info);
    } else {
      throw std::runtime_error("the loaded model is neither a segmentation model nor an SMS model");
    }
  } catch (const std::exception& e) {
    throw std::runtime_error(info.source + ": " + e.what());
  }
  save_exported(m, out_path);
  return export_metadata(m);
}

}  // namespace limoe::stages
