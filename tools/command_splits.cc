// `limoe_train splits`: label-efficient split files drawn as SLidR draws them (limoe/data/fraction_splits.h),
// for the `split_file` key of training configs and `eval --split FILE`.
#include <filesystem>
#include <iostream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "limoe/data/fraction_splits.h"
#include "limoe/data/splits.h"
#include "tools/commands.h"

namespace limoe::tools {

void register_splits_command(CLI::App& app, GlobalOptions& global) {
  struct Args {
    data::DatasetSpec spec;
    std::string split = "train", out;
    std::vector<double> percents{1, 5, 10, 25};
  };
  auto args = std::make_shared<Args>();
  CLI::App* c = app.add_subcommand(
      "splits",
      "Write label-efficient split files (1/5/10/25 %) as SLidR draws them: SemanticKITTI every k-th scan of the "
      "sorted list, nuScenes every k-th scene of the official split (k = 100 / percent)");
  c->add_option("--data,--root", args->spec.root, "Dataset folder (SemanticKITTI or nuScenes layout)")->required();
  c->add_option("--layout", args->spec.layout, "auto | kitti | nuscenes")->capture_default_str();
  c->add_option("--version", args->spec.version, "nuScenes table folder (default: the only v1.0-* present)");
  c->add_option("--split", args->split,
                "all | train | val | test; nuScenes also mini_train | mini_val | slidr_mini_train | slidr_mini_val")
      ->capture_default_str();
  c->add_option("--percent,--fraction", args->percents, "Label fractions in (0, 100]")->capture_default_str();
  c->add_option("--out,-o", args->out,
                "Output: a .txt file for one --percent, else a folder receiving <split>_<p>pct.txt")
      ->required();
  c->callback([args, &global] {
    global.action = [args] {
      namespace fs = std::filesystem;
      const bool one_file = args->percents.size() == 1 && fs::path(args->out).extension() == ".txt";
      if (!one_file) fs::create_directories(args->out);
      for (double p : args->percents) {
        const data::FractionSplit f = data::label_fraction(args->spec, args->split, p);
        std::ostringstream name;
        name << args->split << "_" << p << "pct.txt";
        const std::string path = one_file ? args->out : (fs::path(args->out) / name.str()).string();
        data::write_split_file(path, f.ids, p, f.total);
        std::cout << "wrote " << path << ": " << f.ids.size() << " of " << f.total << " scans";
        if (f.scenes_total > 0) std::cout << " (" << f.scenes_kept << " of " << f.scenes_total << " scenes)";
        std::cout << "\n";
      }
    };
  });
}

}  // namespace limoe::tools
