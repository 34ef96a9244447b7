// The superpixel and data set-up that stage 1 (PretrainTask) and CML (CmlTask) share: the SLIC
// and contrastive keys of their config section, their Task base (data.train + the superpixel
// cache) and the keyed scan.
// Not for: the "image" block (stage 1 reads flip and normalisation, CML only the size) or batches.
#pragma once

#include <memory>
#include <string>

#include "limoe/config/config.h"
#include "limoe/geometry/image_pairing.h"
#include "stages/losses/contrastive_loss.h"
#include "stages/common/dataset_config.h"
#include "stages/common/superpixel_cache.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

// {"num_segments" (>= 1), "ruler" (> 0), "blur_sigma" (>= 0), "iterations" (>= 1),
//  "min_element_percent" (>= 0), "method" ("resized" | "full_resolution"), "compactness" (> 0,
//  full_resolution only), "precomputed_dir" (upstream's PNGs; no SLIC)}; unknown keys are errors.
geometry::SuperpixelOptions read_superpixel_options(config::ConfigObject obj);

// From the stage's section ("pretrain" or "cml"), in this order: "temperature" (> 0), "loss_form"
// ("released" | "paper_eq3"), "min_depth", "pixels" ("upstream" | "floor": the pairing rule of
// geometry::PairingOptions::upstream_pixels), "superpixels" {read_superpixel_options} and
// "superpixel_cache". Every argument's value on entry is the default of its key.
void read_superpoint_keys(config::ConfigObject& section, double& temperature, losses::ContrastiveForm& form,
                          geometry::PairingOptions& pairing, std::string& superpixel_cache);
// data.train of stage 1 and CML (`stage` names it in errors): one sweep per scan (refuse_sweeps),
// data.val as `val` says.
DataSourceConfig read_superpoint_train_data(config::ConfigObject& root, ValData val, const std::string& stage);
// "height" and "width" of the section's "image" object (the network input size, at least 8x8)
// into `pairing`; the caller reads the rest of `image` and calls finish().
void read_image_size(config::ConfigObject& image, geometry::PairingOptions& pairing);

// The Task base of stage 1 and CML: data.train and the cache of its SLIC segments at the network
// image size of `pairing` (`cache_folder` "" = memory only).
class SuperpointTask : public Task {
 public:
  int64_t dataset_size() const override { return data_->size(); }
  const DataSource& data() const { return *data_; }
  SuperpixelCache& superpixel_cache() const { return *cache_; }

 protected:
  SuperpointTask(const DataSourceConfig& train, const std::string& cache_folder,
                 const geometry::PairingOptions& pairing);

  std::shared_ptr<DataSource> data_;
  std::unique_ptr<SuperpixelCache> cache_;
};

// Scan `index` of `source` with its id set (the cache keys superpixels by scan id).
data::Scan keyed_scan(const DataSource& source, int64_t index);

}  // namespace limoe::stages
