// SAX handler that materialises one array element at a time.
#include "limoe/data/json_records.h"

#include <stdexcept>
#include <vector>

namespace limoe::data {
namespace {

using nlohmann::json;

class RecordHandler : public nlohmann::json_sax<json> {
 public:
  RecordHandler(std::string origin, const std::function<void(const json&, size_t)>& on_record)
      : origin_(std::move(origin)), on_record_(on_record) {}

  bool null() override { return value(json(nullptr)); }
  bool boolean(bool v) override { return value(json(v)); }
  bool number_integer(number_integer_t v) override { return value(json(v)); }
  bool number_unsigned(number_unsigned_t v) override { return value(json(v)); }
  bool number_float(number_float_t v, const string_t&) override { return value(json(v)); }
  bool string(string_t& v) override { return value(json(std::move(v))); }
  bool binary(binary_t& v) override { return value(json(json::binary_t(std::move(v)))); }
  bool key(string_t& k) override {
    key_ = std::move(k);
    return true;
  }
  bool start_object(std::size_t) override { return open(json::object()); }
  bool start_array(std::size_t) override {
    if (depth_ == 0) {  // the table itself
      depth_ = 1;
      return true;
    }
    return open(json::array());
  }
  bool end_object() override { return close(); }
  bool end_array() override {
    if (depth_ == 1 && stack_.empty()) {
      depth_ = 0;
      return true;
    }
    return close();
  }
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception& e) override {
    throw std::runtime_error(origin_ + ": malformed JSON: " + e.what());
  }

 private:
  void not_an_array() const { throw std::runtime_error(origin_ + ": expected a JSON array of records"); }

  // A scalar: an element of the table (a bad record the caller will reject) or part of a record.
  bool value(json v) {
    if (depth_ == 0) not_an_array();
    if (stack_.empty()) {
      on_record_(v, count_++);
      return true;
    }
    insert(std::move(v));
    return true;
  }

  bool open(json v) {
    if (depth_ == 0) not_an_array();
    if (stack_.empty()) {
      current_ = std::move(v);
      stack_.push_back(&current_);
      return true;
    }
    stack_.push_back(insert(std::move(v)));
    return true;
  }

  bool close() {
    stack_.pop_back();
    if (stack_.empty()) {
      on_record_(current_, count_++);
      current_ = json();
    }
    return true;
  }

  json* insert(json v) {
    json& parent = *stack_.back();
    if (parent.is_object()) {
      json& slot = parent[key_];
      slot = std::move(v);
      return &slot;
    }
    parent.push_back(std::move(v));
    return &parent.back();
  }

  std::string origin_;
  const std::function<void(const json&, size_t)>& on_record_;
  int depth_ = 0;  // 1 inside the top-level array
  std::string key_;
  json current_;
  std::vector<json*> stack_;  // open containers of the current record
  size_t count_ = 0;
};

}  // namespace

void for_each_json_record(const std::string& text, const std::string& origin,
                          const std::function<void(const json&, size_t)>& on_record) {
  RecordHandler handler(origin, on_record);
  json::sax_parse(text, &handler);
}

}  // namespace limoe::data
