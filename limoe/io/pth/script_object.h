// Typed access to the objects of a TorchScript archive read by read_torch_archive
// (torch_archive_check.h): an object's attributes (its BUILD state dict) by name, every getter's
// error naming the attribute's path. Not for: torch.save trees (pth_file.h find_path) or mapping
// values onto modules (stages/engine/checkpoint_reader.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <string>
#include <utility>
#include <vector>

#include "limoe/io/pth/pickle_value.h"

namespace limoe::io::pth {

// A problem with one attribute. field(): its path ("model", "state/0x55d1/exp_avg"); what(): the
// problem alone ("expected a tensor, got str"), without a file name: the caller adds the file.
class ScriptFieldError : public PthError {
 public:
  ScriptFieldError(std::string field, const std::string& problem) : PthError(problem), field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

class ScriptObject {
 public:
  // `value` must be an object (NEWOBJ / REDUCE placeholder) whose BUILD state is a dict with str
  // keys; otherwise throws ScriptFieldError for `path` ("" for the archive's root).
  ScriptObject(PickleValue value, std::string path);

  // The attributes in file order (keys are str).
  const std::vector<std::pair<PickleValue, PickleValue>>& attributes() const;
  const PickleValue* find(const std::string& name) const;  // nullptr when absent
  // The getters throw ScriptFieldError naming path_of(name) when the attribute is absent or of
  // another kind.
  const PickleValue& get(const std::string& name) const;
  int64_t integer(const std::string& name) const;  // int (a bool or a wider int is an error)
  double real(const std::string& name) const;      // float
  bool boolean(const std::string& name) const;
  const std::string& text(const std::string& name) const;  // str
  const at::Tensor& tensor(const std::string& name) const;
  ScriptObject object(const std::string& name) const;

  std::string path_of(const std::string& name) const { return path_.empty() ? name : path_ + "/" + name; }
  [[noreturn]] void fail(const std::string& name, const std::string& problem) const {
    throw ScriptFieldError(path_of(name), problem);
  }

 private:
  const PickleValue& expect(const std::string& name, PickleKind kind, const char* wanted) const;

  PickleValue value_;
  std::string path_;
};

}  // namespace limoe::io::pth
