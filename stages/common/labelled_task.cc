// LabelledTask: opens data.train / data.val and settles the class count.
#include "stages/common/labelled_task.h"

#include <stdexcept>

namespace limoe::stages {

LabelledTask::LabelledTask(const DataSourceConfig& train, const std::optional<DataSourceConfig>& val,
                           int64_t num_classes)
    : train_(std::make_shared<DataSource>(train)) {
  if (val) val_ = std::make_shared<DataSource>(*val);
  num_classes_ = num_classes > 0 ? num_classes : train_->label_map().num_classes();
  if (val_ && val_->label_map().num_classes() != train_->label_map().num_classes())
    throw std::runtime_error(val->spec.root + ": data.val has " + std::to_string(val_->label_map().num_classes()) +
                             " classes, data.train " + std::to_string(train_->label_map().num_classes()));
}

}  // namespace limoe::stages
