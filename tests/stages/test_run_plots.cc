// `plot`'s library side: curves of a hand-made metrics.jsonl / eval.jsonl land on the pixels the
// documented frame (limoe/viz/line_plot.h: margins 90/20/40/60, 5 % y padding) puts them at; bad
// logs name the file and line.
#include <ATen/ATen.h>

#include <opencv2/imgcodecs.hpp>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <string>

#include "limoe/viz/line_plot.h"
#include "stages/engine/run_plots.h"
#include "tests/support/fixtures.h"

// Catch after torch: c10 pulls in glog, whose CHECK would replace Catch's (tests/README.md).
#include <catch2/catch.hpp>

using Catch::Contains;
namespace fs = std::filesystem;

namespace {

void write_lines(const fs::path& p, const std::string& text) { std::ofstream(p) << text; }

// Rows of column `col` whose RGB equals the first series colour.
std::vector<int> curve_rows(const cv::Mat& bgr, int col) {
  const auto c = limoe::viz::series_colour(0);
  std::vector<int> rows;
  for (int r = 0; r < bgr.rows; ++r) {
    const cv::Vec3b v = bgr.at<cv::Vec3b>(r, col);
    if (v[2] == c[0] && v[1] == c[1] && v[0] == c[2]) rows.push_back(r);
  }
  return rows;
}

// The curve crosses column `col` within 3 rows of `row`, and nowhere else in that column.
void check_curve_at(const cv::Mat& bgr, int col, double row) {
  INFO("column " << col << " expected row " << row);
  const std::vector<int> rows = curve_rows(bgr, col);
  REQUIRE_FALSE(rows.empty());
  for (int r : rows) CHECK(std::abs(r - row) <= 3.0);
}

}  // namespace

TEST_CASE("plot: loss, lr (log) and val mIoU curves sit where their values say", "[plot]") {
  const fs::path run = limoe::test::scratch_dir("plot_run");
  write_lines(run / "metrics.jsonl",
              "{\"step\": 10, \"epoch\": 0, \"lr\": 0.1, \"losses\": {\"loss\": 4.0}}\n"
              "{\"step\": 20, \"epoch\": 0, \"lr\": 0.1, \"losses\": {\"loss\": 3.0}}\n"
              "\n"
              "{\"step\": 30, \"epoch\": 1, \"lr\": 0.01, \"losses\": {\"loss\": 2.0}}\n"
              "{\"step\": 40, \"epoch\": 1, \"lr\": 0.001, \"losses\": {\"loss\": 1.0}}\n");
  write_lines(run / "eval.jsonl", "{\"step\": 20, \"miou\": 30.0}\n{\"step\": 40, \"miou\": 50.0}\n");
  const auto curves = limoe::stages::read_run_curves(run.string());
  REQUIRE(curves.losses.size() == 1);
  CHECK(curves.losses[0].y == std::vector<double>{4, 3, 2, 1});
  const auto files = limoe::stages::write_run_plots(curves, (run / "plots").string());
  REQUIRE(files.size() == 3);
  // Frame by hand: box columns 90..779, rows 40..419 of an 800 x 480 picture.
  const double left = 90, width = 689, bottom = 419, height = 379;
  const cv::Mat loss = cv::imread((run / "plots" / "loss.png").string(), cv::IMREAD_COLOR);
  REQUIRE(loss.cols == 800);
  REQUIRE(loss.rows == 480);
  // x 10..40; y 1..4 padded by 0.15 -> 0.85..4.15.
  auto loss_row = [&](double y) { return bottom - (y - 0.85) / 3.3 * height; };
  check_curve_at(loss, static_cast<int>(std::lround(left + 10.0 / 30 * width)), loss_row(3.0));  // step 20
  check_curve_at(loss, static_cast<int>(std::lround(left + 15.0 / 30 * width)), loss_row(2.5));  // step 25, on the line
  check_curve_at(loss, static_cast<int>(std::lround(left + 20.0 / 30 * width)), loss_row(2.0));  // step 30
  // lr on a log axis: log10 -1..-3 padded by 0.1 -> -3.1..-0.9.
  const cv::Mat lr = cv::imread((run / "plots" / "lr.png").string(), cv::IMREAD_COLOR);
  auto lr_row = [&](double y) { return bottom - (std::log10(y) + 3.1) / 2.2 * height; };
  check_curve_at(lr, static_cast<int>(std::lround(left + 20.0 / 30 * width)), lr_row(0.01));
  check_curve_at(lr, static_cast<int>(std::lround(left + 5.0 / 30 * width)), lr_row(0.1));  // flat part
  // mIoU: x 20..40, y 30..50 padded by 1 -> 29..51.
  const cv::Mat miou = cv::imread((run / "plots" / "val_miou.png").string(), cv::IMREAD_COLOR);
  check_curve_at(miou, static_cast<int>(std::lround(left + 0.5 * width)), bottom - (40.0 - 29) / 22 * height);
  check_curve_at(miou, static_cast<int>(std::lround(left + 0.25 * width)), bottom - (35.0 - 29) / 22 * height);
}

TEST_CASE("plot: malformed logs name the file and line", "[plot]") {
  const fs::path run = limoe::test::scratch_dir("plot_bad");
  CHECK_THROWS_WITH(limoe::stages::read_run_curves(run.string()), Contains(run.string()) && Contains("metrics.jsonl"));
  const std::string m = (run / "metrics.jsonl").string();
  write_lines(m, "{\"step\": 1, \"lr\": 0.1, \"losses\": {\"loss\": 1}}\n{\"step\": 2, \"lr\": 0.1, \"losses\": {\"loss\": 1\n");
  CHECK_THROWS_WITH(limoe::stages::read_run_curves(run.string()), Contains(m + ":2") && Contains("invalid JSON"));
  write_lines(m, "{\"epoch\": 1}\n");
  CHECK_THROWS_WITH(limoe::stages::read_run_curves(run.string()), Contains(m + ":1") && Contains("step"));
  write_lines(m, "{\"step\": 1, \"lr\": \"fast\"}\n");
  CHECK_THROWS_WITH(limoe::stages::read_run_curves(run.string()), Contains(m + ":1") && Contains("lr"));
  write_lines(m, "[1, 2]\n");
  CHECK_THROWS_WITH(limoe::stages::read_run_curves(run.string()), Contains(m + ":1") && Contains("object"));
  write_lines(m, "{\"step\": 1, \"losses\": {\"loss\": 1}}\n");
  write_lines(run / "eval.jsonl", "{\"step\": 1}\n");
  CHECK_THROWS_WITH(limoe::stages::read_run_curves(run.string()), Contains("eval.jsonl:1") && Contains("miou"));
  limoe::viz::PlotSeries bad{"loss", {1, 2}, {1}};
  CHECK_THROWS_WITH(limoe::viz::render_line_plot({bad}, {}), Contains("'loss'"));
}
