// Ground-return model shared by wet ground and snow (after Hahner et al., CVPR 2022): incidence
// angles under a flat-earth assumption, the estimated emitted power and adaptive noise floor of
// the sensor, and Fresnel transmittance of a water film.
// Not for: choosing ground points (callers do that by semantic class).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

namespace limoe::corrupt {

// Incidence angle θ = arccos(-z / |p|) of a ground return (flat earth, sensor frame), in rad.
double flat_earth_incidence(double x, double y, double z);

// Least squares y ≈ a·x + b; returns {a, b}. Needs >= 2 distinct x (else slope 0, mean y).
std::array<double, 2> fit_line(const std::vector<double>& x, const std::vector<double>& y);
// Least squares y ≈ c0·x² + c1·x + c2; returns {c0, c1, c2} (lower order when ill-posed).
std::array<double, 3> fit_quadratic(const std::vector<double>& x, const std::vector<double>& y);

struct LaserEstimate {
  std::vector<double> relative_output;  // [G] estimated emitted power per ground point
  std::vector<double> noise_threshold;  // [G] adaptive noise floor per ground point (not × cosθ)
};

// `distance`, `intensity`, `incidence`: [G] per ground point. The normalised intensity
// n = I / cosθ is fitted linearly against distance; relative output = power_factor · fit.
// The noise floor: in 50 distance bins over [10, 70] m, the lowest normalised intensity above
// `min_level` (Robo3D: 5 on a 0..255 scale; callers pass 5/255 of their full scale); a line
// through those minima (>= 4 bins, else the intensity fit) times noise_floor.
LaserEstimate estimate_laser_parameters(const std::vector<double>& distance, const std::vector<double>& intensity,
                                        const std::vector<double>& incidence, double power_factor,
                                        double noise_floor, double min_level);

// Power transmittance through a water film onto ground of reflectivity rho and back (air ->
// water -> ground -> water -> air, multiple reflections summed), max of s and p polarisation.
double water_transmittance(double incidence, double rho, double n_air = 1.0003, double n_water = 1.33);

}  // namespace limoe::corrupt
