// render_line_plot(): curves drawn with OpenCV primitives (no anti-aliasing, so every curve pixel
// has exactly its series' colour).
#include "limoe/viz/line_plot.h"

#include <ATen/ATen.h>

#include <opencv2/imgproc.hpp>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <stdexcept>

namespace limoe::viz {
namespace {

constexpr int kMarginLeft = 90, kMarginRight = 20, kMarginTop = 40, kMarginBottom = 60;
constexpr int kTicks = 5;

cv::Scalar rgb_scalar(const std::array<uint8_t, 3>& c) { return cv::Scalar(c[0], c[1], c[2]); }  // Mat holds RGB

std::string tick_text(double v, bool log_y) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", log_y ? std::pow(10.0, v) : v);
  return buf;
}

void widen(double* lo, double* hi) {
  if (*hi > *lo) {
    const double pad = 0.05 * (*hi - *lo);
    *lo -= pad;
    *hi += pad;
  } else {
    const double pad = *lo != 0.0 ? 0.05 * std::abs(*lo) : 0.5;
    *lo -= pad;
    *hi += pad;
  }
}

}  // namespace

int PlotFrame::column(double x) const {
  return left + static_cast<int>(std::lround((x - x_min) / (x_max - x_min) * (right - left)));
}

int PlotFrame::row(double y) const {
  const double v = log_y ? std::log10(y) : y;
  return bottom - static_cast<int>(std::lround((v - y_min) / (y_max - y_min) * (bottom - top)));
}

std::array<uint8_t, 3> series_colour(size_t i) {
  static const std::array<std::array<uint8_t, 3>, 8> kColours{{{31, 119, 180},
                                                               {255, 127, 14},
                                                               {44, 160, 44},
                                                               {214, 39, 40},
                                                               {148, 103, 189},
                                                               {140, 86, 75},
                                                               {227, 119, 194},
                                                               {23, 190, 207}}};
  return kColours[i % kColours.size()];
}

PlotFrame plot_frame(const std::vector<PlotSeries>& series, const LinePlotOptions& options) {
  if (options.width < kMarginLeft + kMarginRight + 20 || options.height < kMarginTop + kMarginBottom + 20)
    throw std::invalid_argument("render_line_plot: picture " + std::to_string(options.width) + "x" +
                                std::to_string(options.height) + " is too small");
  double xlo = std::numeric_limits<double>::infinity(), xhi = -xlo, ylo = xlo, yhi = -xlo;
  size_t points = 0;
  for (const auto& s : series) {
    if (s.x.size() != s.y.size())
      throw std::invalid_argument("render_line_plot: series '" + s.name + "' has " + std::to_string(s.x.size()) +
                                  " x values but " + std::to_string(s.y.size()) + " y values");
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i]))
        throw std::invalid_argument("render_line_plot: series '" + s.name + "' point " + std::to_string(i) + " is not finite");
      if (options.log_y && s.y[i] <= 0)
        throw std::invalid_argument("render_line_plot: series '" + s.name + "' point " + std::to_string(i) +
                                    " is <= 0 on a log axis");
      const double y = options.log_y ? std::log10(s.y[i]) : s.y[i];
      xlo = std::min(xlo, s.x[i]);
      xhi = std::max(xhi, s.x[i]);
      ylo = std::min(ylo, y);
      yhi = std::max(yhi, y);
      ++points;
    }
  }
  if (points == 0) throw std::invalid_argument("render_line_plot: no points to draw (" + options.title + ")");
  if (xhi == xlo) {
    xlo -= 0.5;
    xhi += 0.5;
  }
  widen(&ylo, &yhi);
  PlotFrame f;
  f.left = kMarginLeft;
  f.right = options.width - 1 - kMarginRight;
  f.top = kMarginTop;
  f.bottom = options.height - 1 - kMarginBottom;
  f.x_min = xlo;
  f.x_max = xhi;
  f.y_min = ylo;
  f.y_max = yhi;
  f.log_y = options.log_y;
  return f;
}

at::Tensor render_line_plot(const std::vector<PlotSeries>& series, const LinePlotOptions& options) {
  const PlotFrame f = plot_frame(series, options);
  cv::Mat img(options.height, options.width, CV_8UC3, cv::Scalar(255, 255, 255));
  const cv::Scalar black(0, 0, 0), grid(225, 225, 225);
  const int font = cv::FONT_HERSHEY_SIMPLEX;
  // Grid and ticks first, so that curves are drawn over them.
  for (int i = 0; i < kTicks; ++i) {
    const double t = static_cast<double>(i) / (kTicks - 1);
    const int cx = f.left + static_cast<int>(std::lround(t * (f.right - f.left)));
    const int ry = f.bottom - static_cast<int>(std::lround(t * (f.bottom - f.top)));
    cv::line(img, {cx, f.top}, {cx, f.bottom}, grid, 1, cv::LINE_8);
    cv::line(img, {f.left, ry}, {f.right, ry}, grid, 1, cv::LINE_8);
    cv::line(img, {cx, f.bottom}, {cx, f.bottom + 5}, black, 1, cv::LINE_8);
    cv::line(img, {f.left - 5, ry}, {f.left, ry}, black, 1, cv::LINE_8);
    const std::string xt = tick_text(f.x_min + t * (f.x_max - f.x_min), false);
    const std::string yt = tick_text(f.y_min + t * (f.y_max - f.y_min), f.log_y);
    int base = 0;
    const cv::Size xs = cv::getTextSize(xt, font, 0.4, 1, &base), ys = cv::getTextSize(yt, font, 0.4, 1, &base);
    cv::putText(img, xt, {cx - xs.width / 2, f.bottom + 20}, font, 0.4, black, 1, cv::LINE_AA);
    cv::putText(img, yt, {f.left - 8 - ys.width, ry + ys.height / 2}, font, 0.4, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {f.left, f.top}, {f.right, f.bottom}, black, 1, cv::LINE_8);
  int base = 0;
  const cv::Size title = cv::getTextSize(options.title, font, 0.6, 1, &base);
  cv::putText(img, options.title, {(options.width - title.width) / 2, 25}, font, 0.6, black, 1, cv::LINE_AA);
  const cv::Size xl = cv::getTextSize(options.x_label, font, 0.5, 1, &base);
  cv::putText(img, options.x_label, {(f.left + f.right - xl.width) / 2, options.height - 15}, font, 0.5, black, 1,
              cv::LINE_AA);
  if (!options.y_label.empty()) {
    // Vertical label: drawn horizontally on a scratch picture and rotated.
    const std::string yl = options.y_label + (options.log_y ? " (log)" : "");
    const cv::Size ts = cv::getTextSize(yl, font, 0.5, 1, &base);
    cv::Mat label(ts.height + base + 4, ts.width + 4, CV_8UC3, cv::Scalar(255, 255, 255));
    cv::putText(label, yl, {2, ts.height + 2}, font, 0.5, black, 1, cv::LINE_AA);
    cv::Mat rotated;
    cv::rotate(label, rotated, cv::ROTATE_90_COUNTERCLOCKWISE);
    const int y0 = std::max(0, (f.top + f.bottom - rotated.rows) / 2);
    if (rotated.rows + y0 <= img.rows && rotated.cols + 4 <= f.left)
      rotated.copyTo(img(cv::Rect(4, y0, rotated.cols, rotated.rows)));
  }
  for (size_t s = 0; s < series.size(); ++s) {
    const cv::Scalar colour = rgb_scalar(series_colour(s));
    const auto& xs = series[s].x;
    const auto& ys = series[s].y;
    for (size_t i = 0; i < xs.size(); ++i) {
      const cv::Point p(f.column(xs[i]), f.row(ys[i]));
      if (i == 0) cv::circle(img, p, 1, colour, cv::FILLED, cv::LINE_8);  // a lone point still shows
      else cv::line(img, {f.column(xs[i - 1]), f.row(ys[i - 1])}, p, colour, 2, cv::LINE_8);
    }
  }
  // Legend, top right inside the box.
  const int lx = f.right - 170;
  for (size_t s = 0; s < series.size(); ++s) {
    const int ly = f.top + 15 + 18 * static_cast<int>(s);
    cv::line(img, {lx, ly}, {lx + 25, ly}, rgb_scalar(series_colour(s)), 2, cv::LINE_8);
    cv::putText(img, series[s].name, {lx + 32, ly + 5}, font, 0.45, black, 1, cv::LINE_AA);
  }
  at::Tensor out = at::empty({options.height, options.width, 3}, at::kByte);
  std::memcpy(out.data_ptr<uint8_t>(), img.data, static_cast<size_t>(img.total() * img.elemSize()));
  return out;
}

}  // namespace limoe::viz
