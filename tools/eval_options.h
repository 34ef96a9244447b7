// The options eval, infer and export share for test-time augmentation (--tta) and infer's
// benchmark submissions (--submission and its meta flags), each checked at parse time. Not for:
// the logic behind them (stages/eval/tta.h, stages/eval/submission.h).
#pragma once

#include <CLI/CLI.hpp>

#include <cstdint>
#include <string>

#include "stages/eval/submission.h"
#include "stages/eval/tta.h"

namespace limoe::tools {

inline void add_tta_option(CLI::App* app, int64_t& tta) {
  app->add_option("--tta", tta,
                  "Test-time augmentation: 1 = none, or an even number of views (2..32): N/2 z-rotations by 360/(N/2) "
                  "degrees, each unflipped and y-flipped; softmax scores summed (docs/evaluation.md)")
      ->capture_default_str()
      ->check(CLI::Validator(
          [](std::string& s) -> std::string {
            try {
              size_t used = 0;
              const long long n = std::stoll(s, &used);
              if (used != s.size()) return "expected an integer, got '" + s + "'";
              stages::tta_views(n);
            } catch (const std::invalid_argument& e) {
              return std::string(e.what()).find("--tta") == 0 ? std::string(e.what()) : "expected an integer, got '" + s + "'";
            } catch (const std::out_of_range&) {
              return "the integer " + s + " does not fit in 64 bits";
            }
            return "";
          },
          "N"));
}

inline void add_submission_options(CLI::App* app, stages::SubmissionOptions& s, std::string& version) {
  app->add_option("--submission", s.format,
                  "Benchmark layout: nuscenes (lidarseg/<split>/<lidar token>_lidarseg.bin uint8 ids 1..16 + "
                  "<split>/submission.json; needs a nuScenes root) or semantickitti (sequences/SS/predictions/"
                  "NNNNNN.label; needs a SemanticKITTI root)")
      ->check(CLI::IsMember({"nuscenes", "semantickitti"}));
  app->add_option("--submission-split", s.split, "nuScenes submission: eval set folder name")->capture_default_str();
  app->add_option("--submission-classes", s.class_map,
                  "nuScenes submission: JSON {model class: nuScenes class} for models not trained on the 16 nuScenes "
                  "classes (e.g. configs/submission/synthetic_to_nuscenes.json)");
  app->add_option("--use-camera", s.use_camera, "submission.json meta.use_camera")->capture_default_str();
  app->add_option("--use-lidar", s.use_lidar, "submission.json meta.use_lidar")->capture_default_str();
  app->add_option("--use-radar", s.use_radar, "submission.json meta.use_radar")->capture_default_str();
  app->add_option("--use-map", s.use_map, "submission.json meta.use_map")->capture_default_str();
  app->add_option("--use-external", s.use_external, "submission.json meta.use_external")->capture_default_str();
  app->add_option("--version", version, "nuScenes roots: table folder (e.g. v1.0-test; default: the only one)");
}

}  // namespace limoe::tools
