// The SLIC / contrastive keys, the SuperpointTask base and keyed scans of stage 1 and CML.
#include "stages/common/superpoint_setup.h"

#include <exception>

namespace limoe::stages {

geometry::SuperpixelOptions read_superpixel_options(config::ConfigObject obj) {
  geometry::SuperpixelOptions o;
  o.num_segments = obj.get<int>("num_segments", o.num_segments);
  o.ruler = obj.get<double>("ruler", o.ruler);
  o.blur_sigma = obj.get<double>("blur_sigma", o.blur_sigma);
  o.iterations = obj.get<int>("iterations", o.iterations);
  o.min_element_percent = obj.get<int>("min_element_percent", o.min_element_percent);
  const std::string method = obj.get<std::string>("method", o.full_resolution ? "full_resolution" : "resized");
  if (method != "resized" && method != "full_resolution")
    obj.fail("method", "expected \"resized\" or \"full_resolution\", got \"" + method + "\"");
  o.full_resolution = method == "full_resolution";
  o.compactness = obj.get<double>("compactness", o.compactness);
  o.precomputed_dir = obj.get<std::string>("precomputed_dir", o.precomputed_dir);
  if (!(o.compactness > 0)) obj.fail("compactness", "must be > 0");
  if (o.num_segments < 1) obj.fail("num_segments", "must be >= 1");
  if (!(o.ruler > 0)) obj.fail("ruler", "must be > 0");
  if (o.blur_sigma < 0) obj.fail("blur_sigma", "must be >= 0");
  if (o.iterations < 1) obj.fail("iterations", "must be >= 1");
  if (o.min_element_percent < 0) obj.fail("min_element_percent", "must be >= 0");
  obj.finish();
  return o;
}

void read_superpoint_keys(config::ConfigObject& p, double& temperature, losses::ContrastiveForm& form,
                          geometry::PairingOptions& pairing, std::string& superpixel_cache) {
  temperature = p.get<double>("temperature", temperature);
  if (!(temperature > 0)) p.fail("temperature", "must be > 0");
  const std::string form_name = p.get<std::string>("loss_form", "released");
  try {
    form = losses::parse_contrastive_form(form_name);
  } catch (const std::exception& e) {
    p.fail("loss_form", e.what());
  }
  pairing.min_depth = p.get<double>("min_depth", pairing.min_depth);
  const std::string pixels = p.get<std::string>("pixels", pairing.upstream_pixels ? "upstream" : "floor");
  if (pixels != "upstream" && pixels != "floor") p.fail("pixels", "expected \"upstream\" or \"floor\", got \"" + pixels + "\"");
  pairing.upstream_pixels = pixels == "upstream";
  if (p.has("superpixels")) pairing.superpixels = read_superpixel_options(p.object("superpixels"));
  superpixel_cache = p.get<std::string>("superpixel_cache", superpixel_cache);
}

DataSourceConfig read_superpoint_train_data(config::ConfigObject& root, ValData val, const std::string& stage) {
  DataSourceConfig train = DataParts::read(root, val).train;
  refuse_sweeps(train, stage);
  return train;
}

void read_image_size(config::ConfigObject& image, geometry::PairingOptions& pairing) {
  pairing.height = image.get<int64_t>("height", pairing.height);
  pairing.width = image.get<int64_t>("width", pairing.width);
  if (pairing.height < 8 || pairing.width < 8) image.fail("height", "image size must be at least 8x8");
}

SuperpointTask::SuperpointTask(const DataSourceConfig& train, const std::string& cache_folder,
                               const geometry::PairingOptions& pairing)
    : data_(std::make_shared<DataSource>(train)),
      cache_(std::make_unique<SuperpixelCache>(cache_folder, pairing.superpixels, pairing.height, pairing.width)) {}

data::Scan keyed_scan(const DataSource& source, int64_t index) {
  data::Scan scan = source.get(index);
  if (scan.id.empty()) scan.id = source.id(index);
  return scan;
}

}  // namespace limoe::stages
