// LabelledTask: opens data.train / data.val and settles the class count.
#include "stages/common/labelled_task.h"

#include <stdexcept>

namespace limoe::stages {

LabelledTask::LabelledTask(const DataSourceConfig& train, const std::optional<DataSourceConfig>& val,
                           int64_t num_classes)
    : train_(std::make_shared<DataSource>(train)) {
  if (val) val_ = std::make_shared<DataSource>(*val);
  const data::LabelMap& map = train_->label_map();
  // A head with fewer outputs than the label map has classes meets labels it cannot score
  // (cross_entropy's kernel refused them mid-step); with more, it trains outputs no label names.
  if (num_classes > 0 && num_classes != map.num_classes())
    throw std::runtime_error("model.num_classes: " + std::to_string(num_classes) + " does not match the " +
                             std::to_string(map.num_classes()) + " classes of data.train's label map \"" + map.name +
                             "\"" + (map.path.empty() ? "" : " (" + map.path + ")") + "; expected " +
                             std::to_string(map.num_classes()) + ", or leave model.num_classes out");
  num_classes_ = map.num_classes();
  if (val_ && val_->label_map().num_classes() != train_->label_map().num_classes())
    throw std::runtime_error(val->spec.root + ": data.val has " + std::to_string(val_->label_map().num_classes()) +
                             " classes, data.train " + std::to_string(train_->label_map().num_classes()));
}

}  // namespace limoe::stages
