// Uniform (every k-th) label-efficient splits and their text files.
#include "limoe/data/splits.h"

#include <cmath>
#include <filesystem>
#include <sstream>
#include <stdexcept>

#include "limoe/io/atomic_file.h"

namespace limoe::data {

std::vector<std::string> uniform_split(const std::vector<std::string>& ids, double percent) {
  if (!(percent > 0.0 && percent <= 100.0))
    throw std::invalid_argument("uniform_split: percent must be in (0, 100], got " + std::to_string(percent));
  // Every k-th scan; k capped at the list length (a tiny percent keeps the first scan; the cast of
  // a huge 100 / percent would be undefined).
  const double step = std::max(1.0, std::round(100.0 / percent));
  const size_t k = step >= static_cast<double>(ids.size()) ? std::max<size_t>(ids.size(), 1) : static_cast<size_t>(step);
  std::vector<std::string> out;
  for (size_t i = 0; i < ids.size(); i += k) out.push_back(ids[i]);
  return out;
}

std::vector<std::string> kitti_split_sequences(const std::string& split) {
  if (split == "train") return {"00", "01", "02", "03", "04", "05", "06", "07", "09", "10"};
  if (split == "val") return {"08"};
  if (split == "test") return {"11", "12", "13", "14", "15", "16", "17", "18", "19", "20", "21"};
  return {};
}

void write_split_file(const std::string& path, const std::vector<std::string>& ids, double percent,
                      size_t total) {
  std::ostringstream os;
  os << "# limoe split percent=" << percent << " of " << total << " scans\n";
  for (const auto& id : ids) {
    if (id.empty() || id.find('\n') != std::string::npos || id[0] == '#')
      throw std::invalid_argument(path + ": scan id '" + id + "' cannot be written to a split file");
    os << id << "\n";
  }
  io::write_text_atomically(path, os.str());
}

std::vector<std::string> read_split_file(const std::string& path) {
  std::istringstream in(io::read_file(path));
  std::string line;
  std::vector<std::string> ids;
  bool header = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.rfind("# limoe split", 0) == 0) {
      header = true;
      continue;
    }
    if (line.empty() || line[0] == '#') continue;
    ids.push_back(line);
  }
  if (!header) throw std::runtime_error(path + ": not a split file (missing '# limoe split' header)");
  if (ids.empty()) throw std::runtime_error(path + ": split file lists no scans");
  return ids;
}

std::vector<std::string> write_standard_splits(const std::string& folder,
                                               const std::vector<std::string>& ids) {
  std::vector<std::string> paths;
  for (double p : standard_split_percents()) {
    std::ostringstream name;
    name << "split_" << p << "pct.txt";
    const std::string path = (std::filesystem::path(folder) / name.str()).string();
    write_split_file(path, uniform_split(ids, p), p, ids.size());
    paths.push_back(path);
  }
  return paths;
}

}  // namespace limoe::data
