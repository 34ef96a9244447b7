// Line charts of training curves (loss, lr, mIoU against step) as [H, W, 3] uint8 RGB pictures.
// Not for: reading metrics files (stages/engine/run_curves.h) or point-cloud pictures (bev.h).
#pragma once

#include <ATen/core/Tensor.h>

#include <array>
#include <string>
#include <vector>

namespace limoe::viz {

struct PlotSeries {
  std::string name;        // legend entry
  std::vector<double> x;   // ascending is not required; drawn in the given order
  std::vector<double> y;   // same length as x; finite
};

struct LinePlotOptions {
  int width = 800, height = 480;
  std::string title, x_label = "step", y_label;
  bool log_y = false;  // log10 y axis (every y must be > 0)
};

// Where the plot box and axis ranges lie, so that callers (and tests) can map values to pixels:
// the box spans columns [left, right] and rows [top, bottom] (inclusive); x_min..x_max is the
// data's x range (a single x: ±0.5), y_min..y_max the data's y range (log10 of it with log_y)
// widened by 5 % of its span on each side (a flat series: ±0.5, or ±5 % of |y| when y != 0).
// pixel column = left + (x - x_min) / (x_max - x_min) * (right - left), rounded;
// pixel row    = bottom - (y - y_min) / (y_max - y_min) * (bottom - top), rounded.
struct PlotFrame {
  int left = 0, right = 0, top = 0, bottom = 0;
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  bool log_y = false;
  int column(double x) const;
  int row(double y) const;
};

// Margins: left 90, right 20, top 40, bottom 60 pixels. Throws naming the series for size
// mismatches, no points at all, non-finite values, or y <= 0 with log_y.
PlotFrame plot_frame(const std::vector<PlotSeries>& series, const LinePlotOptions& options);

// The chart: white background, black axes with 5 labelled ticks on each, grid lines, title,
// axis labels, a legend (top right) and each series as a 2-pixel polyline in series_colour(i).
at::Tensor render_line_plot(const std::vector<PlotSeries>& series, const LinePlotOptions& options);

// RGB colour of the i-th series (a fixed 8-colour cycle; none is grey, black or white).
std::array<uint8_t, 3> series_colour(size_t i);

}  // namespace limoe::viz
