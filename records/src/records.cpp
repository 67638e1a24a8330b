#include "rectify_records/records.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace rectify {

RunSummary summarise(const std::vector<TickRecord>& ticks) {
  RunSummary s;
  double sum_m = 0, sum_t = 0, sum_tz = 0, sum_rx = 0, sum_ry = 0, sum_plane = 0;
  constexpr double kDeg = 180.0 / 3.14159265358979323846;
  int64_t ticks_plane = 0;
  for (const auto& r : ticks) {
    if (!r.moving) continue;
    ++s.ticks_moving;
    if (std::isfinite(r.sensor_plane_true_y_m)) {
      ++ticks_plane;
      sum_plane += r.sensor_plane_true_y_m * r.sensor_plane_true_y_m;
    }
    sum_t += r.true_y_m * r.true_y_m;
    sum_tz += r.true_z_m * r.true_z_m;
    sum_rx += r.true_rx_rad * r.true_rx_rad;
    s.max_true_rx_deg = std::max(s.max_true_rx_deg, std::fabs(r.true_rx_rad) * kDeg);
    sum_ry += r.true_ry_rad * r.true_ry_rad;
    s.max_true_ry_deg = std::max(s.max_true_ry_deg, std::fabs(r.true_ry_rad) * kDeg);
    s.max_true_mm = std::max(s.max_true_mm, std::fabs(r.true_y_m) * 1e3);
    s.max_joint_lag_rad = std::max(s.max_joint_lag_rad, r.joint_lag_rad);
    if (r.measured) {
      if (!r.measured_valid) {
        ++s.samples_invalid;
        continue;
      }
      ++s.samples_measured;
      sum_m += r.measured_y_m * r.measured_y_m;
      s.max_measured_mm = std::max(s.max_measured_mm, std::fabs(r.measured_y_m) * 1e3);
    }
  }
  if (s.samples_measured) s.rms_measured_mm = std::sqrt(sum_m / static_cast<double>(s.samples_measured)) * 1e3;
  if (s.ticks_moving) {
    s.rms_true_mm = std::sqrt(sum_t / static_cast<double>(s.ticks_moving)) * 1e3;
    s.rms_true_z_mm = std::sqrt(sum_tz / static_cast<double>(s.ticks_moving)) * 1e3;
    s.rms_true_rx_deg = std::sqrt(sum_rx / static_cast<double>(s.ticks_moving)) * kDeg;
    s.rms_true_ry_deg = std::sqrt(sum_ry / static_cast<double>(s.ticks_moving)) * kDeg;
  }
  if (ticks_plane) s.rms_true_sensor_plane_mm = std::sqrt(sum_plane / static_cast<double>(ticks_plane)) * 1e3;
  if (!ticks.empty()) s.simulated_s = ticks.back().t_s;
  return s;
}

std::string summary_json(const RunSummary& s, const std::string& extra) {
  std::ostringstream f;
  f.precision(17);
  // JSON has no NaN or infinity: null (no sensor-plane error; a log's non-finite truth).
  auto num = [](double v) -> std::string {
    if (!std::isfinite(v)) return "null";
    std::ostringstream t;
    t.precision(17);
    t << v;
    return t.str();
  };
  f << "{\"rms_measured_mm\": " << num(s.rms_measured_mm) << ", \"max_measured_mm\": " << num(s.max_measured_mm)
    << ", \"rms_true_mm\": " << num(s.rms_true_mm) << ", \"max_true_mm\": " << num(s.max_true_mm)
    << ", \"rms_true_z_mm\": " << num(s.rms_true_z_mm) << ", \"rms_true_rx_deg\": " << num(s.rms_true_rx_deg)
    << ", \"max_true_rx_deg\": " << num(s.max_true_rx_deg) << ", \"rms_true_ry_deg\": " << num(s.rms_true_ry_deg)
    << ", \"max_true_ry_deg\": " << num(s.max_true_ry_deg) << ", \"samples_measured\": " << s.samples_measured
    << ", \"samples_invalid\": " << s.samples_invalid << ", \"ticks_moving\": " << s.ticks_moving
    << ", \"simulated_s\": " << num(s.simulated_s) << ", \"wall_s\": " << num(s.wall_s)
    << ", \"rays_per_measurement\": " << num(s.rays_per_measurement)
    << ", \"rms_true_sensor_plane_mm\": " << num(s.rms_true_sensor_plane_mm);
  if (!extra.empty()) f << ", " << extra;
  f << "}\n";
  return f.str();
}

void write_csv(const std::string& path, const std::vector<TickRecord>& ticks) {
  std::ofstream f(path);
  if (!f) throw std::runtime_error("cannot write CSV " + path);
  f << "tick,t_s,path_distance_m,moving,measured,measured_valid,measured_y_m,measured_z_m,"
       "true_y_m,true_z_m,correction_y_m,correction_z_m,joint_lag_rad,state,limits,true_rx_rad,true_ry_rad\n";
  f.precision(17);
  for (const auto& r : ticks) {
    f << r.tick << ',' << r.t_s << ',' << r.path_distance_m << ',' << r.moving << ',' << r.measured << ','
      << r.measured_valid << ',' << r.measured_y_m << ',' << r.measured_z_m << ',' << r.true_y_m << ',' << r.true_z_m
      << ',' << r.correction_y_m << ',' << r.correction_z_m << ',' << r.joint_lag_rad << ',' << r.state << ','
      << r.limits << ',' << r.true_rx_rad << ',' << r.true_ry_rad << '\n';
  }
  // A full disk shows only here: the stream fails on flush or close.
  f.close();
  if (f.fail()) throw std::runtime_error("writing CSV " + path + " failed");
}

std::vector<TickRecord> read_csv(const std::string& path) {
  std::ifstream f(path);
  if (!f) throw std::runtime_error("cannot read CSV " + path);
  std::string line;
  std::getline(f, line);  // header
  std::vector<TickRecord> ticks;
  long number = 1;
  while (std::getline(f, line)) {
    ++number;
    if (line.empty()) continue;
    std::istringstream in(line);
    TickRecord r;
    char c = 0;
    int moving = 0, measured = 0, valid = 0;
    in >> r.tick >> c >> r.t_s >> c >> r.path_distance_m >> c >> moving >> c >> measured >> c >> valid >> c >>
        r.measured_y_m >> c >> r.measured_z_m >> c >> r.true_y_m >> c >> r.true_z_m >> c >> r.correction_y_m >> c >>
        r.correction_z_m >> c >> r.joint_lag_rad >> c >> r.state >> c >> r.limits;
    if (!in) throw std::runtime_error(path + ":" + std::to_string(number) + ": not a rectify tick row");
    // Columns added in 0.3: older CSVs end at limits.
    if (in >> c && !(in >> r.true_rx_rad >> c >> r.true_ry_rad))
      throw std::runtime_error(path + ":" + std::to_string(number) + ": not a rectify tick row (true_rx_rad)");
    r.moving = moving != 0;
    r.measured = measured != 0;
    r.measured_valid = valid != 0;
    ticks.push_back(r);
  }
  return ticks;
}

}  // namespace rectify
