// Reading "pretrain.superflow".
#include "stages/pretrain/superflow_config.h"

#include <cmath>
#include <stdexcept>

namespace limoe::stages {

Paradigm parse_paradigm(const std::string& name) {
  if (name == "slidr") return Paradigm::kSlidr;
  if (name == "superflow") return Paradigm::kSuperflow;
  throw std::runtime_error("stage-1 paradigm: unknown value \"" + name + "\" (expected slidr | superflow)");
}

SuperflowConfig SuperflowConfig::read(config::ConfigObject obj) {
  SuperflowConfig c;
  const std::string source = obj.get<std::string>("superpixels", "class_mask");
  if (source == "class_mask") c.superpixels = SuperpixelSource::kClassMask;
  else if (source == "slic") c.superpixels = SuperpixelSource::kSlic;
  else obj.fail("superpixels", "expected \"class_mask\" or \"slic\", got \"" + source + "\"");
  c.sweeps = obj.get<int64_t>("sweeps", c.sweeps);
  if (c.sweeps < 0 || c.sweeps > 30) obj.fail("sweeps", "must be in [0, 30]");
  c.frame_step = obj.get<int64_t>("frame_step", c.frame_step);
  if (c.frame_step < 1) obj.fail("frame_step", "must be >= 1");
  if (obj.has("weights")) {
    auto w = obj.object("weights");
    auto weight = [&w](const char* key, double& value) {
      value = w.get<double>(key, value);
      if (!(value >= 0) || !std::isfinite(value)) w.fail(key, "must be a finite number >= 0");
    };
    weight("spatial", c.weights.spatial);
    weight("d2s", c.weights.d2s);
    weight("temporal", c.weights.temporal);
    w.finish();
  }
  if (c.superpixels == SuperpixelSource::kSlic && c.weights.temporal > 0)
    obj.fail("weights", "the temporal (flow) term matches superpixels across frames by id, which needs "
                        "\"superpixels\": \"class_mask\"; with \"slic\" set weights.temporal to 0");
  obj.finish();
  return c;
}

}  // namespace limoe::stages
