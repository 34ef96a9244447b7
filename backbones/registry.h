// Builds a backbone by name from its JSON config; the one explicit list of nets.
// Not for: image encoders (backbones/image_encoder.h) or training.
#pragma once

#include <nlohmann/json_fwd.hpp>

#include <memory>
#include <string>
#include <vector>

#include "backbones/backbone.h"

namespace limoe::backbones {

// `cfg` is a backbone object {"type": name, ...} (json_path names it in errors), or a whole
// config holding model.backbone. Unknown type or key throws naming the JSON path.
std::shared_ptr<Backbone> build_backbone(const nlohmann::json& cfg,
                                         const std::string& json_path = "model.backbone");

// Names accepted by build_backbone, in registry order.
std::vector<std::string> registered_backbones();

// The paper-size base config of a registered net (configs/_base_/models/<file>), as a path
// relative to the source tree.
std::string base_config_file(const std::string& name);

}  // namespace limoe::backbones
