// nuScenes table loading: strict field checks, token indices and foreign-key resolution.
#include "limoe/data/nuscenes_tables.h"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <functional>
#include <set>
#include <stdexcept>

#include "limoe/data/file_bytes.h"
#include "limoe/data/json_records.h"

namespace limoe::data {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

// Where a record sits, for messages: "<dir>/sample_data.json: record 12 (token abc...)".
struct Where {
  std::string file;
  size_t index = 0;
  std::string token;
  std::string str() const {
    return file + ": record " + std::to_string(index) + (token.empty() ? "" : " (token " + token + ")");
  }
};

[[noreturn]] void fail(const Where& w, const std::string& what) { throw std::runtime_error(w.str() + ": " + what); }

// Streams the records of <dir>/<table>.json; a missing optional table has no records.
void for_each_record(const std::string& dir, const std::string& table, bool required, bool* present,
                     const std::function<void(const json&, size_t)>& on_record) {
  const std::string path = (fs::path(dir) / (table + ".json")).string();
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    if (required) throw std::runtime_error(path + ": nuScenes table '" + table + "' not found");
    if (present) *present = false;
    return;
  }
  if (present) *present = true;
  for_each_json_record(read_file_text(path, "nuScenes table"), path, on_record);
}

const json& field(const json& rec, const char* name, const Where& w) {
  if (!rec.is_object()) fail(w, "record is not a JSON object");
  auto it = rec.find(name);
  if (it == rec.end()) fail(w, std::string("missing field '") + name + "'");
  return *it;
}

std::string get_string(const json& rec, const char* name, const Where& w) {
  const json& v = field(rec, name, w);
  if (!v.is_string()) fail(w, std::string("field '") + name + "' must be a string");
  return v.get<std::string>();
}

double get_number(const json& rec, const char* name, const Where& w) {
  const json& v = field(rec, name, w);
  if (!v.is_number()) fail(w, std::string("field '") + name + "' must be a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) fail(w, std::string("field '") + name + "' is not finite");
  return d;
}

template <size_t N>
std::array<double, N> get_vector(const json& rec, const char* name, const Where& w) {
  const json& v = field(rec, name, w);
  if (!v.is_array() || v.size() != N)
    fail(w, std::string("field '") + name + "' must be an array of " + std::to_string(N) + " numbers");
  std::array<double, N> out{};
  for (size_t i = 0; i < N; ++i) {
    if (!v[i].is_number()) fail(w, std::string("field '") + name + "' must hold numbers only");
    out[i] = v[i].get<double>();
    if (!std::isfinite(out[i])) fail(w, std::string("field '") + name + "' is not finite");
  }
  return out;
}

Quat get_rotation(const json& rec, const Where& w) {
  Quat q = get_vector<4>(rec, "rotation", w);
  const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
  if (std::abs(n - 1.0) > 1e-2)
    fail(w, "rotation quaternion [w, x, y, z] has norm " + std::to_string(n) + ", expected 1");
  for (double& c : q) c /= n;
  return q;
}

// The optional "camera_intrinsic" of a calibrated_sensor record: absent or [] for a LiDAR, else a
// camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0.
std::optional<Mat3> get_camera_intrinsic(const json& rec, const Where& w) {
  const auto it = rec.find("camera_intrinsic");
  if (it == rec.end() || (it->is_array() && it->empty())) return std::nullopt;
  if (!it->is_array() || it->size() != 3) fail(w, "camera_intrinsic must be [] or a 3x3 array");
  Mat3 k{};
  for (size_t r = 0; r < 3; ++r) {
    const json& row = (*it)[r];
    if (!row.is_array() || row.size() != 3) fail(w, "camera_intrinsic must be [] or a 3x3 array");
    for (size_t c = 0; c < 3; ++c) {
      if (!row[c].is_number()) fail(w, "camera_intrinsic must hold numbers only");
      k[r * 3 + c] = row[c].get<double>();
    }
  }
  // A zero or garbled matrix would project every point to NaN or to one pixel without a word.
  const bool finite = std::all_of(k.begin(), k.end(), [](double v) { return std::isfinite(v); });
  if (!finite || !(k[0] > 0) || !(k[4] > 0) || k[3] != 0 || k[6] != 0 || k[7] != 0 || k[8] != 1)
    fail(w, "camera_intrinsic is not a camera matrix [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0 (got fx " +
                std::to_string(k[0]) + ", fy " + std::to_string(k[4]) + ", last row [" + std::to_string(k[6]) + ", " +
                std::to_string(k[7]) + ", " + std::to_string(k[8]) + "])");
  return k;
}

template <typename T>
void index_tokens(const std::vector<T>& rows, std::unordered_map<std::string, size_t>& index,
                  const std::string& file) {
  index.reserve(rows.size());
  for (size_t i = 0; i < rows.size(); ++i)
    if (!index.emplace(rows[i].token, i).second)
      fail({file, i, rows[i].token}, "duplicate token");
}

std::string table_file(const std::string& dir, const char* table) {
  return (fs::path(dir) / (std::string(table) + ".json")).string();
}

template <typename Map>
const auto& lookup(const Map& index, const std::string& token, const std::string& dir, const char* table) {
  auto it = index.find(token);
  if (it == index.end())
    throw std::runtime_error(table_file(dir, table) + ": no record with token '" + token + "'");
  return it->second;
}

// Streams the records of a table into `rows`: each row's token read first (so every later message
// names it), then `fill(record, where, row)` for the rest; then indexes the tokens when `index` is
// given. `required` and `present` as for for_each_record.
template <typename T, typename Fill>
void read_rows(const std::string& dir, const char* table, bool required, bool* present, std::vector<T>& rows,
               std::unordered_map<std::string, size_t>* index, Fill&& fill) {
  const std::string file = table_file(dir, table);
  for_each_record(dir, table, required, present, [&](const json& rec, size_t i) {
    Where w{file, i, {}};
    T row;
    row.token = get_string(rec, "token", w);
    w.token = row.token;
    fill(rec, w, row);
    rows.push_back(std::move(row));
  });
  if (index) index_tokens(rows, *index, file);
}

}  // namespace

NuScenesTables NuScenesTables::load(const std::string& table_dir) {
  require_directory(table_dir, "nuScenes table");
  NuScenesTables t;
  t.dir_ = table_dir;
  const std::string f_sample = table_file(table_dir, "sample"), f_sd = table_file(table_dir, "sample_data"),
                    f_cs = table_file(table_dir, "calibrated_sensor"), f_ep = table_file(table_dir, "ego_pose"),
                    f_sensor = table_file(table_dir, "sensor"), f_cat = table_file(table_dir, "category");

  read_rows(table_dir, "sensor", true, nullptr, t.sensors_, &t.sensor_index_,
            [&](const json& rec, const Where& w, NuSensor& s) {
              s.channel = get_string(rec, "channel", w);
              s.modality = get_string(rec, "modality", w);
            });
  read_rows(table_dir, "calibrated_sensor", true, nullptr, t.calibrated_sensors_, &t.calibrated_sensor_index_,
            [&](const json& rec, const Where& w, NuCalibratedSensor& c) {
              c.sensor_token = get_string(rec, "sensor_token", w);
              if (!t.sensor_index_.count(c.sensor_token))
                fail(w, "sensor_token '" + c.sensor_token + "' not found in " + f_sensor);
              c.translation = get_vector<3>(rec, "translation", w);
              c.rotation = get_rotation(rec, w);
              c.camera_intrinsic = get_camera_intrinsic(rec, w);
            });
  read_rows(table_dir, "ego_pose", true, nullptr, t.ego_poses_, &t.ego_pose_index_,
            [&](const json& rec, const Where& w, NuEgoPose& e) {
              e.translation = get_vector<3>(rec, "translation", w);
              e.rotation = get_rotation(rec, w);
              e.timestamp = get_number(rec, "timestamp", w);
            });
  bool has_scene = false;
  std::set<std::string> scene_tokens;
  for_each_record(table_dir, "scene", false, &has_scene, [&](const json& rec, size_t i) {
    scene_tokens.insert(get_string(rec, "token", {table_file(table_dir, "scene"), i, {}}));
  });
  read_rows(table_dir, "sample", true, nullptr, t.samples_, &t.sample_index_,
            [&](const json& rec, const Where& w, NuSample& s) {
              s.scene_token = get_string(rec, "scene_token", w);
              s.timestamp = get_number(rec, "timestamp", w);
              if (has_scene && !scene_tokens.count(s.scene_token))
                fail(w, "scene_token '" + s.scene_token + "' not found in " + table_file(table_dir, "scene"));
            });
  read_rows(table_dir, "sample_data", true, nullptr, t.sample_data_, &t.sample_data_index_,
            [&](const json& rec, const Where& w, NuSampleData& d) {
              d.sample_token = get_string(rec, "sample_token", w);
              d.ego_pose_token = get_string(rec, "ego_pose_token", w);
              d.calibrated_sensor_token = get_string(rec, "calibrated_sensor_token", w);
              d.filename = get_string(rec, "filename", w);
              if (rec.contains("fileformat")) d.fileformat = get_string(rec, "fileformat", w);
              if (rec.contains("width")) d.width = static_cast<int64_t>(get_number(rec, "width", w));
              if (rec.contains("height")) d.height = static_cast<int64_t>(get_number(rec, "height", w));
              d.timestamp = get_number(rec, "timestamp", w);
              const json& kf = field(rec, "is_key_frame", w);
              if (!kf.is_boolean()) fail(w, "field 'is_key_frame' must be true or false");
              d.is_key_frame = kf.get<bool>();
              if (rec.contains("prev")) d.prev = get_string(rec, "prev", w);
              if (rec.contains("next")) d.next = get_string(rec, "next", w);
              if (!t.sample_index_.count(d.sample_token))
                fail(w, "sample_token '" + d.sample_token + "' not found in " + f_sample);
              if (!t.ego_pose_index_.count(d.ego_pose_token))
                fail(w, "ego_pose_token '" + d.ego_pose_token + "' not found in " + f_ep);
              if (!t.calibrated_sensor_index_.count(d.calibrated_sensor_token))
                fail(w, "calibrated_sensor_token '" + d.calibrated_sensor_token + "' not found in " + f_cs);
            });
  for (size_t i = 0; i < t.sample_data_.size(); ++i) {
    const NuSampleData& d = t.sample_data_[i];
    if (!d.is_key_frame) continue;
    const std::string& channel = t.sensor_of(d).channel;
    auto& by_channel = t.keyframes_[d.sample_token];
    if (!by_channel.emplace(channel, d.token).second)
      fail({f_sd, i, d.token}, "sample '" + d.sample_token + "' has two key-frame records for channel " + channel);
  }
  read_rows(table_dir, "lidarseg", false, &t.has_lidarseg_, t.lidarseg_, nullptr,
            [&](const json& rec, const Where& w, NuLidarseg& l) {
              l.sample_data_token = get_string(rec, "sample_data_token", w);
              l.filename = get_string(rec, "filename", w);
              if (!t.sample_data_index_.count(l.sample_data_token))
                fail(w, "sample_data_token '" + l.sample_data_token + "' not found in " + f_sd);
              if (!t.lidarseg_by_sample_data_.emplace(l.sample_data_token, t.lidarseg_.size()).second)
                fail(w, "second lidarseg record for sample_data " + l.sample_data_token);
            });
  bool has_category = false;
  std::set<int64_t> seen;
  for_each_record(table_dir, "category", false, &has_category, [&](const json& rec, size_t i) {
    Where w{f_cat, i, {}};
    get_string(rec, "token", w);
    get_string(rec, "name", w);
    if (!rec.contains("index")) return;  // plain v1.0 / Lyft categories have no lidarseg index
    const double idx = get_number(rec, "index", w);
    if (idx < 0 || idx != std::floor(idx)) fail(w, "field 'index' must be a non-negative integer");
    if (!seen.insert(static_cast<int64_t>(idx)).second)
      fail(w, "category index " + std::to_string(static_cast<int64_t>(idx)) + " appears twice");
  });
  return t;
}

const NuSampleData* NuScenesTables::find_sample_data(const std::string& token) const {
  auto it = sample_data_index_.find(token);
  return it == sample_data_index_.end() ? nullptr : &sample_data_[it->second];
}

const NuSample& NuScenesTables::sample(const std::string& token) const {
  return samples_[lookup(sample_index_, token, dir_, "sample")];
}
const NuSampleData& NuScenesTables::sample_data(const std::string& token) const {
  return sample_data_[lookup(sample_data_index_, token, dir_, "sample_data")];
}
const NuCalibratedSensor& NuScenesTables::calibrated_sensor(const std::string& token) const {
  return calibrated_sensors_[lookup(calibrated_sensor_index_, token, dir_, "calibrated_sensor")];
}
const NuEgoPose& NuScenesTables::ego_pose(const std::string& token) const {
  return ego_poses_[lookup(ego_pose_index_, token, dir_, "ego_pose")];
}
const NuSensor& NuScenesTables::sensor(const std::string& token) const {
  return sensors_[lookup(sensor_index_, token, dir_, "sensor")];
}
const NuSensor& NuScenesTables::sensor_of(const NuSampleData& sd) const {
  return sensor(calibrated_sensor(sd.calibrated_sensor_token).sensor_token);
}

const std::map<std::string, std::string>& NuScenesTables::keyframes(const std::string& sample_token) const {
  static const std::map<std::string, std::string> kNone;
  sample(sample_token);  // throws for an unknown sample
  auto it = keyframes_.find(sample_token);
  return it == keyframes_.end() ? kNone : it->second;
}

const NuLidarseg* NuScenesTables::lidarseg_for(const std::string& sample_data_token) const {
  auto it = lidarseg_by_sample_data_.find(sample_data_token);
  return it == lidarseg_by_sample_data_.end() ? nullptr : &lidarseg_[it->second];
}

Mat4 NuScenesTables::sensor_to_ego(const NuSampleData& sd) const {
  const NuCalibratedSensor& cs = calibrated_sensor(sd.calibrated_sensor_token);
  return rigid_from_pose(cs.translation, cs.rotation);
}

Mat4 NuScenesTables::ego_to_global(const NuSampleData& sd) const {
  const NuEgoPose& e = ego_pose(sd.ego_pose_token);
  return rigid_from_pose(e.translation, e.rotation);
}

Mat4 NuScenesTables::lidar_to_camera(const NuSampleData& lidar, const NuSampleData& camera) const {
  const Mat4 lidar_to_global = mat4_mul(ego_to_global(lidar), sensor_to_ego(lidar));
  const Mat4 global_to_cam = mat4_mul(rigid_inverse(sensor_to_ego(camera)), rigid_inverse(ego_to_global(camera)));
  return mat4_mul(global_to_cam, lidar_to_global);
}

}  // namespace limoe::data
