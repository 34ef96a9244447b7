// Evaluation runner: scan selection, per-scan forward + confusion counts, JSON / table output, and
// the robustness run over a corrupted-dataset manifest.
#include "stages/eval/evaluate.h"

#include <ATen/ATen.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>
#include <sstream>
#include <stdexcept>
#include <unordered_map>

#include "limoe/corrupt/corruption_registry.h"
#include "limoe/data/kitti_flat_reader.h"
#include "limoe/data/multi_sweep_scan.h"
#include "limoe/data/nuscenes_splits.h"
#include "limoe/data/point_file.h"
#include "limoe/data/splits.h"
#include "limoe/io/atomic_file.h"
#include "limoe/io/json_text.h"
#include "stages/common/eval_record.h"
#include "stages/eval/tta.h"

namespace limoe::stages {
namespace {
namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); }

bool is_split_file(const std::string& s) {
  return s.find('/') != std::string::npos || (s.size() > 4 && s.compare(s.size() - 4, 4, ".txt") == 0);
}

std::vector<std::string> present_sequences(const std::string& root) {
  std::vector<std::string> out;
  const fs::path dir = fs::path(root) / "sequences";
  if (fs::is_directory(dir))
    for (const auto& e : fs::directory_iterator(dir))
      if (e.is_directory()) out.push_back(e.path().filename().string());
  std::sort(out.begin(), out.end());
  return out;
}

std::string join(const std::vector<std::string>& v) {
  std::string s;
  for (const auto& x : v) s += (s.empty() ? "" : " ") + x;
  return s.empty() ? "none" : s;
}

std::string fmt(double v, int decimals = 2) {
  if (std::isnan(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", decimals, v);
  return buf;
}

std::string pad(const std::string& s, size_t w, bool right = true) {
  if (s.size() >= w) return s;
  return right ? std::string(w - s.size(), ' ') + s : s + std::string(w - s.size(), ' ');
}

}  // namespace

SelectedScans select_scans(const EvalData& d) {
  data::DatasetSpec spec = d.spec;
  if (spec.cameras.empty()) spec.cameras = {"none"};
  spec.load_images = false;
  spec.load_labels = true;
  const bool kitti_split = d.split == "train" || d.split == "val" || d.split == "test";
  const bool named_split = kitti_split || data::is_nuscenes_split_name(d.split);
  if (!named_split && d.split != "all" && !is_split_file(d.split))
    throw std::invalid_argument("--split: '" + d.split + "' is none of all, train, val, test, mini_train, mini_val, "
                                "slidr_mini_train, slidr_mini_val or a split file (*.txt)");
  SelectedScans sel;
  if (data::is_flat_kitti_layout(spec.root)) {
    if (named_split) throw std::runtime_error(spec.root + ": --split " + d.split + " needs sequences/; this folder has velodyne/ only");
    sel.dataset = data::open_flat_kitti(spec.root, spec.label_map);
  } else {
    sel.dataset = data::open_dataset(spec);
  }
  std::vector<std::string> wanted_ids;  // nuScenes named split: its sample tokens
  if (named_split && sel.dataset->layout() == "nuscenes") {
    const std::string version = spec.version.empty() ? data::find_nuscenes_version(spec.root) : spec.version;
    const std::string table_dir = (fs::path(spec.root) / version).string();
    wanted_ids = data::nuscenes_samples_in_scenes(table_dir, data::nuscenes_split_scenes(d.split));
    if (wanted_ids.empty())
      throw std::runtime_error(table_dir + ": no sample belongs to a scene of the nuScenes " + d.split +
                               " split (scene.json names none of its scenes; train/val are v1.0-trainval, test is "
                               "v1.0-test, mini_train/mini_val are v1.0-mini)");
  } else if (named_split) {
    if (!kitti_split)
      throw std::runtime_error(spec.root + ": --split " + d.split + " is a nuScenes scene split; this is a " +
                               sel.dataset->layout() + " dataset (use train, val, test, all or a split file)");
    const std::vector<std::string> present = present_sequences(spec.root);
    std::vector<std::string> wanted;
    for (const auto& s : data::kitti_split_sequences(d.split))
      if (std::find(present.begin(), present.end(), s) != present.end() &&
          (d.spec.sequences.empty() || std::find(d.spec.sequences.begin(), d.spec.sequences.end(), s) != d.spec.sequences.end()))
        wanted.push_back(s);
    if (wanted.empty())
      throw std::runtime_error(spec.root + ": --split " + d.split + " needs sequence(s) " +
                               join(data::kitti_split_sequences(d.split)) + "; present: " + join(present) +
                               " (use --split all or --sequences)");
    spec.sequences = wanted;
    sel.dataset = data::open_dataset(spec);
  }
  std::vector<std::string> ids = sel.dataset->ids();
  if (!wanted_ids.empty()) {
    const std::set<std::string> keep(wanted_ids.begin(), wanted_ids.end());
    for (size_t i = 0; i < ids.size(); ++i)
      if (keep.count(ids[i])) sel.rows.push_back(i);
  } else if (is_split_file(d.split)) {
    std::unordered_map<std::string, size_t> row;
    for (size_t i = 0; i < ids.size(); ++i) row.emplace(ids[i], i);
    for (const auto& id : data::read_split_file(d.split)) {
      auto it = row.find(id);
      if (it == row.end()) throw std::runtime_error(d.split + ": scan '" + id + "' is not in the dataset at " + spec.root);
      sel.rows.push_back(it->second);
    }
  } else {
    for (size_t i = 0; i < ids.size(); ++i) sel.rows.push_back(i);
  }
  if (d.max_scans > 0 && static_cast<int64_t>(sel.rows.size()) > d.max_scans) sel.rows.resize(static_cast<size_t>(d.max_scans));
  if (sel.rows.empty()) throw std::runtime_error(spec.root + ": no scans selected (split " + d.split + ")");
  return sel;
}

EvalResult evaluate_segmentor(const LoadedSegmentor& model, const EvalData& d,
                              const std::function<void(const EvalProgress&)>& progress) {
  const auto t0 = Clock::now();
  tta_views(d.tta);  // a bad --tta fails before any scan is read
  SelectedScans sel = select_scans(d);
  const data::LabelMap& lm = sel.dataset->label_map();
  const int64_t C = model.num_classes;
  if (lm.num_classes() != C)
    throw std::runtime_error(d.spec.root + ": the dataset's label map '" + lm.name + "' has " +
                             std::to_string(lm.num_classes()) + " classes but the checkpoint " + model.path +
                             " predicts " + std::to_string(C) + " (pass --label-map of the training data)");
  EvalResult r;
  r.confusion = metrics::ConfusionMatrix(C);
  r.class_names = lm.class_names;
  r.dataset = d.spec.root;
  r.split = d.split;
  r.tta = d.tta;
  if (model.all_logits)
    for (const auto& n : model.net_names) r.nets.emplace_back(n, metrics::ConfusionMatrix(C));
  const int64_t total = static_cast<int64_t>(sel.rows.size());
  const int64_t sweeps = d.sweeps >= 0 ? d.sweeps : trained_sweeps(model);
  for (size_t k = 0; k < sel.rows.size(); ++k) {
    // Sweep points are labelled ignore: the confusion counts the key frame's points only.
    data::Scan scan = sweeps > 0 ? data::with_earlier_sweeps(*sel.dataset, sel.rows[k], sweeps, C).scan
                                 : sel.dataset->get(sel.rows[k]);
    if (!scan.has_labels())
      throw std::runtime_error(scan.source + ": no labels for this scan; eval needs ground truth (use infer)");
    scan.cameras.clear();
    data::validate_scan(scan, C);
    const data::Batch batch = data::collate({scan});
    const auto tf = Clock::now();
    at::Tensor logits;
    if (model.all_logits) {
      const std::vector<at::Tensor> all = tta_vote(model.all_logits, scan, d.tta);
      if (all.size() != r.nets.size() + 1)
        throw std::runtime_error(model.path + ": the sms model gave " + std::to_string(all.size()) + " logit tensors for " +
                                 std::to_string(r.nets.size()) + " nets");
      for (size_t n = 0; n < r.nets.size(); ++n) r.nets[n].second.update(all[n].argmax(1), batch.labels);
      logits = all.back();
    } else {
      logits = tta_logits(model, scan, d.tta);
    }
    r.forward_seconds += seconds_since(tf);
    if (logits.dim() != 2 || logits.size(0) != batch.num_points() || logits.size(1) != C)
      throw std::runtime_error(scan.source + ": the model gave logits of shape " + std::to_string(logits.size(0)) +
                               " x " + std::to_string(logits.dim() > 1 ? logits.size(1) : 0) + " for " +
                               std::to_string(batch.num_points()) + " points and " + std::to_string(C) + " classes");
    r.confusion.update(logits.argmax(1), batch.labels);
    ++r.scans;
    if (progress) progress(EvalProgress{r.scans, total, scan.id});
  }
  r.seconds = seconds_since(t0);
  return r;
}

nlohmann::json EvalResult::to_json() const {
  nlohmann::json j;
  const int64_t C = confusion.num_classes();
  const auto iou = confusion.iou();
  const auto acc = confusion.class_accuracy();
  nlohmann::json per = nlohmann::json::object(), per_acc = nlohmann::json::object(), rows = nlohmann::json::array(), matrix = nlohmann::json::array();
  for (int64_t c = 0; c < C; ++c) {
    const std::string name = c < static_cast<int64_t>(class_names.size()) ? class_names[c] : std::to_string(c);
    const nlohmann::json v = std::isnan(iou[c]) ? nlohmann::json(nullptr) : nlohmann::json(100.0 * iou[c]);
    per[name] = v;
    const nlohmann::json a = std::isnan(acc[c]) ? nlohmann::json(nullptr) : nlohmann::json(100.0 * acc[c]);
    per_acc[name] = a;
    int64_t fp = 0, fn = 0, points = 0;
    nlohmann::json row = nlohmann::json::array();
    for (int64_t o = 0; o < C; ++o) {
      row.push_back(confusion.count(c, o));
      points += confusion.count(c, o);
      if (o != c) fn += confusion.count(c, o), fp += confusion.count(o, c);
    }
    matrix.push_back(row);
    rows.push_back({{"class", name}, {"iou", v}, {"acc", a}, {"tp", confusion.count(c, c)}, {"fp", fp}, {"fn", fn}, {"points", points}});
  }
  j["dataset"] = dataset;
  j["split"] = split;
  j["miou"] = 100.0 * confusion.miou();
  j["accuracy"] = 100.0 * confusion.accuracy();
  j["macc"] = 100.0 * confusion.macc();
  j["iou"] = per;
  j["acc"] = per_acc;
  j["classes"] = class_names;
  j["per_class"] = rows;
  j["confusion"] = matrix;
  j["tta"] = tta;
  nlohmann::json views = nlohmann::json::array();
  if (tta >= 1)
    for (const auto& v : tta_views(tta)) views.push_back(v.name());
  j["tta_views"] = views;
  j["scans"] = scans;
  j["points"] = confusion.total();
  j["seconds"] = seconds;
  j["forward_seconds"] = forward_seconds;
  j["scans_per_second"] = seconds > 0 ? static_cast<double>(scans) / seconds : 0.0;
  if (!nets.empty()) {
    nlohmann::json by_net = nlohmann::json::object();
    for (const auto& [name, cm] : nets) by_net[name] = confusion_summary(cm, class_names);
    j["nets"] = by_net;
  }
  return j;
}

std::string format_eval_table(const EvalResult& r, bool confusion) {
  const nlohmann::json j = r.to_json();
  size_t w = 5;
  for (const auto& n : r.class_names) w = std::max(w, n.size());
  std::ostringstream os;
  os << pad("class", w, false) << "  " << pad("IoU %", 7) << "  " << pad("Acc %", 7) << "  " << pad("TP", 10) << "  " << pad("FP", 10) << "  "
     << pad("FN", 10) << "  " << pad("points", 10) << "\n";
  os << std::string(w + 2 * 9 + 4 * 12, '-') << "\n";
  for (const auto& row : j["per_class"]) {
    const double iou = row["iou"].is_null() ? std::nan("") : row["iou"].get<double>();
    const double acc = row["acc"].is_null() ? std::nan("") : row["acc"].get<double>();
    os << pad(row["class"].get<std::string>(), w, false) << "  " << pad(fmt(iou), 7) << "  " << pad(fmt(acc), 7) << "  "
       << pad(std::to_string(row["tp"].get<int64_t>()), 10) << "  " << pad(std::to_string(row["fp"].get<int64_t>()), 10)
       << "  " << pad(std::to_string(row["fn"].get<int64_t>()), 10) << "  "
       << pad(std::to_string(row["points"].get<int64_t>()), 10) << "\n";
  }
  os << std::string(w + 2 * 9 + 4 * 12, '-') << "\n";
  os << pad("mIoU", w, false) << "  " << pad(fmt(j["miou"].get<double>()), 7) << "\n";
  os << pad("mAcc", w, false) << "  " << pad("", 7) << "  " << pad(fmt(j["macc"].get<double>()), 7) << "\n";
  os << pad("accuracy", w, false) << "  " << pad(fmt(j["accuracy"].get<double>()), 7) << "  (all points)\n";
  for (const auto& [name, cm] : r.nets)
    os << pad("net " + name, w, false) << "  " << pad(fmt(100.0 * cm.miou()), 7) << "  (mIoU of its own logits)\n";
  if (r.tta > 1) os << "TTA: " << r.tta << " views (sum of softmax scores)\n";
  os << r.scans << " scans, " << r.confusion.total() << " labelled points, " << fmt(r.seconds, 1) << " s ("
     << fmt(j["scans_per_second"].get<double>(), 2) << " scans/s)\n";
  if (confusion) {
    const int64_t C = r.confusion.num_classes();
    os << "\nconfusion matrix (rows: ground truth, columns: prediction, in class order)\n";
    for (int64_t t = 0; t < C; ++t) {
      os << pad(t < static_cast<int64_t>(r.class_names.size()) ? r.class_names[t] : std::to_string(t), w, false);
      for (int64_t p = 0; p < C; ++p) os << " " << pad(std::to_string(r.confusion.count(t, p)), 8);
      os << "\n";
    }
  }
  return os.str();
}

nlohmann::json RobustnessRun::to_json() const {
  nlohmann::json j;
  j["clean"] = clean.to_json();
  nlohmann::json sets_j = nlohmann::json::array();
  for (const auto& s : sets) {
    nlohmann::json e = s.result.to_json();
    e.erase("confusion");  // 24 matrices drown the file; per-class IoU and counts stay
    e["corruption"] = s.corruption;
    e["severity"] = s.severity;
    sets_j.push_back(e);
  }
  j["sets"] = sets_j;
  j["robustness"] = nlohmann::json::parse(metrics::robustness_to_json(report));
  return j;
}

RobustnessRun evaluate_robustness(const LoadedSegmentor& model, const std::string& dir, EvalData clean,
                                  const std::string& baseline_name,
                                  const std::function<void(const std::string&, const EvalProgress&)>& progress) {
  const fs::path manifest_path = fs::path(dir) / "corruptions.json";
  nlohmann::json m;
  if (fs::exists(manifest_path)) {
    m = io::read_json_file(manifest_path.string());
  } else {
    // A released Robo3D SemanticKITTI-C folder: <dir>/<corruption>/<severity>/{velodyne,labels}.
    nlohmann::json settings = nlohmann::json::array();
    for (const auto& c : corrupt::corruption_names())
      for (const char* sev : {"light", "moderate", "heavy"})
        if (fs::is_directory(fs::path(dir) / c / sev / "velodyne")) settings.push_back({{"corruption", c}, {"severity", sev}});
    if (settings.empty())
      throw std::runtime_error(manifest_path.string() + ": not found, and " + dir +
                               " holds no <corruption>/<severity>/velodyne folders; --robustness needs the folder "
                               "`limoe_train corrupt` wrote or a released SemanticKITTI-C");
    if (clean.spec.root.empty())
      throw std::runtime_error(dir + ": a folder without corruptions.json; pass the clean set with --data");
    m = {{"benchmark", "semantickitti-c"}, {"layout", "kitti"}, {"settings", settings}};
    if (!clean.spec.label_map.empty()) m["label_map"] = clean.spec.label_map;
  }
  if (!m.is_object() || !m.contains("settings") || !m["settings"].is_array())
    throw std::runtime_error(manifest_path.string() + ": expected an object with a \"settings\" list");
  const std::string benchmark = m.value("benchmark", std::string("semantickitti-c"));
  const std::string layout = m.value("layout", std::string("kitti"));
  std::string label_map = m.value("label_map", std::string());
  const std::string label_map_path = m.value("label_map_path", std::string());
  if (!label_map_path.empty() && fs::exists(label_map_path)) label_map = label_map_path;

  RobustnessRun run;
  std::map<std::string, std::map<std::string, double>> miou;  // corruption -> severity -> mIoU %
  std::vector<std::string> order;
  std::vector<std::string> clean_sequences;
  for (const auto& s : m["settings"]) {
    if (!s.is_object() || !s.contains("corruption") || !s.contains("severity"))
      throw std::runtime_error(manifest_path.string() + ": a setting without \"corruption\" / \"severity\"");
    RobustnessSet set;
    set.corruption = s["corruption"].get<std::string>();
    set.severity = s["severity"].get<std::string>();
    // The folder as the writer names it, relative to where the manifest is now (the tree may
    // have moved since it was written).
    set.root = (fs::path(dir) / set.corruption / set.severity).string();
    if (!fs::is_directory(set.root)) continue;
    EvalData d;
    d.spec.root = set.root;
    d.spec.layout = layout == "nuscenes" ? "nuscenes" : data::is_flat_kitti_layout(set.root) ? "auto" : "kitti";
    d.spec.label_map = label_map;
    d.spec.version = m.value("version", std::string());
    d.max_scans = clean.max_scans;
    d.tta = clean.tta;
    if (clean_sequences.empty() && d.spec.layout == "kitti") clean_sequences = present_sequences(set.root);
    const std::string name = set.corruption + "/" + set.severity;
    set.result = evaluate_segmentor(model, d, [&](const EvalProgress& p) {
      if (progress) progress(name, p);
    });
    miou[set.corruption][set.severity] = 100.0 * set.result.confusion.miou();
    if (std::find(order.begin(), order.end(), set.corruption) == order.end()) order.push_back(set.corruption);
    run.sets.push_back(std::move(set));
  }
  if (run.sets.empty())
    throw std::runtime_error(manifest_path.string() + ": none of its " + std::to_string(m["settings"].size()) +
                             " settings exists under " + dir);

  if (clean.spec.root.empty()) {
    clean.spec.root = m.value("input_root", std::string());
    if (clean.spec.root.empty()) throw std::runtime_error(manifest_path.string() + ": no input_root; pass the clean set with --data");
    clean.spec.layout = layout == "nuscenes" ? "nuscenes" : "kitti";
    if (clean.spec.label_map.empty()) clean.spec.label_map = label_map;
    if (clean.spec.layout == "kitti") {
      clean.spec.label_dir = m.value("label_dir", clean.spec.label_dir);
      if (clean.spec.sequences.empty()) clean.spec.sequences = clean_sequences;
    } else {
      clean.spec.version = m.value("version", std::string());
    }
  }
  run.clean = evaluate_segmentor(model, clean, [&](const EvalProgress& p) {
    if (progress) progress("clean", p);
  });

  std::map<std::string, std::vector<double>> per;
  for (const auto& [name, by_sev] : miou) {
    std::vector<double> v;
    for (const char* sev : {"light", "moderate", "heavy"})
      if (by_sev.count(sev)) v.push_back(by_sev.at(sev));
    if (v.size() == 3) {
      per[name] = v;
    } else {
      // Some severities only: their mean stands for the average (CE/RR then use averages).
      double sum = 0;
      for (double x : v) sum += x;
      per[name] = {sum / static_cast<double>(v.size())};
    }
  }
  const std::string base_path = metrics::find_robustness_baseline(
      baseline_name.empty() ? metrics::default_robustness_baseline(benchmark) : baseline_name);
  const metrics::RobustnessBaseline base = metrics::load_robustness_baseline(base_path);
  run.report = metrics::compute_robustness(per, 100.0 * run.clean.confusion.miou(), base);
  return run;
}

}  // namespace limoe::stages
