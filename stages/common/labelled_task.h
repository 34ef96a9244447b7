// The Task base of the stages that train on point labels (probe / finetune, SMS): data.train, the
// optional data.val and the class count, opened and checked once, with their accessors.
// Not for: stage 1, pretrain-2d or CML (no labels, or only data.train), nor the loop (trainer.h).
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "stages/common/dataset_config.h"
#include "stages/engine/trainer.h"

namespace limoe::stages {

class LabelledTask : public Task {
 public:
  int64_t dataset_size() const override { return train_->size(); }

  // `num_classes` of the config when > 0, else the size of data.train's label map.
  int64_t num_classes() const { return num_classes_; }
  const DataSource& train_data() const { return *train_; }
  const DataSource* val_data() const { return val_.get(); }
  std::vector<std::string> class_names() const { return train_->label_map().class_names; }

 protected:
  // Throws naming data.val's root when its label map has another class count than data.train's.
  LabelledTask(const DataSourceConfig& train, const std::optional<DataSourceConfig>& val, int64_t num_classes);

  std::shared_ptr<DataSource> train_;
  std::shared_ptr<DataSource> val_;
  int64_t num_classes_ = 0;
};

}  // namespace limoe::stages
