// Palettes: the two published tables (converted from BGR to RGB) and a generated fallback.
#include "limoe/viz/palette.h"

#include <ATen/ATen.h>

#include <cmath>
#include <stdexcept>
#include <string>

namespace limoe::viz {
namespace {

// semantic-kitti-api config/semantic-kitti.yaml color_map at the raw id of each train class
// (learning_map_inv: car 10, bicycle 11, motorcycle 15, truck 18, other-vehicle 20, person 30,
// bicyclist 31, motorcyclist 32, road 40, parking 44, sidewalk 48, other-ground 49, building 50,
// fence 51, vegetation 70, trunk 71, terrain 72, pole 80, traffic-sign 81), as RGB.
const std::vector<Rgb> kSemanticKitti = {
    {100, 150, 245}, {100, 230, 245}, {30, 60, 150},  {80, 30, 180},  {0, 0, 255},    {255, 30, 30},  {255, 40, 200},
    {150, 30, 90},   {255, 0, 255},   {255, 150, 255}, {75, 0, 75},   {175, 0, 75},   {255, 200, 0},  {255, 120, 50},
    {0, 175, 0},     {135, 60, 0},    {150, 240, 80},  {255, 240, 150}, {255, 0, 0}};

// Robo3D create/nuscenes_c/incomplete_echo/nuscenes.yaml color_map keys 1..16 (train id + 1), RGB.
const std::vector<Rgb> kNuScenes = {
    {255, 120, 50}, {100, 230, 245}, {100, 80, 250}, {100, 150, 245}, {0, 0, 255},   {30, 60, 150},
    {255, 30, 30},  {255, 0, 0},     {255, 40, 200}, {80, 30, 180},   {255, 0, 255}, {175, 0, 75},
    {75, 0, 75},    {150, 240, 80},  {255, 200, 0},  {0, 175, 0}};

const Rgb kIgnore{0, 0, 0};

Rgb hsv(double h, double s, double v) {
  const double c = v * s, hp = std::fmod(h, 1.0) * 6.0, x = c * (1 - std::fabs(std::fmod(hp, 2.0) - 1)), m = v - c;
  double r = 0, g = 0, b = 0;
  if (hp < 1) r = c, g = x;
  else if (hp < 2) r = x, g = c;
  else if (hp < 3) g = c, b = x;
  else if (hp < 4) g = x, b = c;
  else if (hp < 5) r = x, b = c;
  else r = c, b = x;
  const auto q = [m](double u) { return static_cast<uint8_t>(std::lround(255.0 * (u + m))); };
  return {q(r), q(g), q(b)};
}

}  // namespace

std::vector<Rgb> generated_palette(int64_t num_classes) {
  std::vector<Rgb> out;
  for (int64_t c = 0; c < num_classes; ++c)
    out.push_back(hsv(0.618033988749895 * static_cast<double>(c), 0.75, c % 2 ? 0.7 : 0.95));
  out.push_back(kIgnore);
  return out;
}

std::vector<Rgb> class_palette(const data::LabelMap& labels) {
  const int64_t C = labels.num_classes();
  std::vector<Rgb> out;
  if (labels.name == "semantickitti" && C == static_cast<int64_t>(kSemanticKitti.size())) out = kSemanticKitti;
  else if (labels.name == "nuscenes" && C == static_cast<int64_t>(kNuScenes.size())) out = kNuScenes;
  else return generated_palette(C);
  out.push_back(kIgnore);
  return out;
}

at::Tensor colourize(const at::Tensor& ids, const std::vector<Rgb>& palette) {
  TORCH_CHECK(ids.dim() == 1, "colourize: ids must be [N], got ", ids.sizes());
  const at::Tensor v = ids.to(at::kLong).contiguous();
  const int64_t n = v.size(0), k = static_cast<int64_t>(palette.size());
  at::Tensor out = at::empty({n, 3}, at::kByte);
  const int64_t* p = v.data_ptr<int64_t>();
  uint8_t* o = out.data_ptr<uint8_t>();
  for (int64_t i = 0; i < n; ++i) {
    if (p[i] < 0 || p[i] >= k)
      throw std::out_of_range("colourize: id " + std::to_string(p[i]) + " at point " + std::to_string(i) +
                              " outside the palette of " + std::to_string(k) + " colours");
    const Rgb& c = palette[static_cast<size_t>(p[i])];
    o[3 * i] = c[0], o[3 * i + 1] = c[1], o[3 * i + 2] = c[2];
  }
  return out;
}

at::Tensor error_colours(const at::Tensor& pred, const at::Tensor& target, int64_t ignore_index) {
  TORCH_CHECK(pred.dim() == 1 && target.dim() == 1 && pred.size(0) == target.size(0),
              "error_colours: pred and target must be [N] of one length, got ", pred.sizes(), " and ", target.sizes());
  const at::Tensor p = pred.to(at::kLong).contiguous(), t = target.to(at::kLong).contiguous();
  const int64_t n = p.size(0);
  at::Tensor out = at::empty({n, 3}, at::kByte);
  const int64_t* pp = p.data_ptr<int64_t>();
  const int64_t* tp = t.data_ptr<int64_t>();
  uint8_t* o = out.data_ptr<uint8_t>();
  for (int64_t i = 0; i < n; ++i) {
    const Rgb& c = tp[i] == ignore_index ? kIgnoredGrey : pp[i] == tp[i] ? kCorrectGrey : kWrongRed;
    o[3 * i] = c[0], o[3 * i + 1] = c[1], o[3 * i + 2] = c[2];
  }
  return out;
}

}  // namespace limoe::viz
