// The record of a run, tick by tick, and its summary: what the in-process
// loop, rectify-sim and rectify-report (from an lcm-logger log, a real
// robot's included) all produce, through the same summarise(). No
// simulator here: the report tool links this alone.
#pragma once

#include <cstdint>
#include <limits>
#include <string>
#include <vector>

namespace rectify {

// One servo tick of a run, as recorded.
struct TickRecord {
  int64_t tick = 0;
  double t_s = 0;
  double path_distance_m = 0;  // along the real seam (truth)
  bool moving = false;         // the programmed joints changed since the previous tick
  bool measured = false;       // a seam sample was delivered this tick
  bool measured_valid = false;
  double measured_y_m = 0, measured_z_m = 0;  // x_E as the sensor reported (delivered this tick)
  int64_t measured_capture_utime = 0;
  double true_y_m = 0, true_z_m = 0;  // true x_E at the tool point now
  double true_rx_rad = 0;             // and its roll about the direction of travel (plate tilt left to correct)
  double true_ry_rad = 0;             // and its pitch about the lateral axis (travel angle left to correct)
  // Diagnostic: true lateral x_E in the laser plane (ahead of the tool by the
  // look-ahead); NaN where not known (a log, or the plane past the seam).
  double sensor_plane_true_y_m = std::numeric_limits<double>::quiet_NaN();
  double correction_y_m = 0, correction_z_m = 0;  // librectify task correction, sensor frame
  double joint_lag_rad = 0;                       // max |commanded(prev) - measured|
  int state = 0;                                  // rectify_state
  uint32_t limits = 0;
};

struct RunSummary {
  // Lateral (y) error over the seam traverse, mm (what people read).
  double rms_measured_mm = 0, max_measured_mm = 0;  // sensor samples captured while moving
  double rms_true_mm = 0, max_true_mm = 0;          // every servo tick while moving
  double rms_true_z_mm = 0;
  double rms_true_rx_deg = 0, max_true_rx_deg = 0;  // roll error at the tool, every tick while moving
  double rms_true_ry_deg = 0, max_true_ry_deg = 0;  // pitch error at the tool, every tick while moving
  // Diagnostic: RMS of sensor_plane_true_y_m over the moving ticks that have
  // it; NaN (JSON null) if none. Equals rms_true_mm at zero look-ahead.
  double rms_true_sensor_plane_mm = std::numeric_limits<double>::quiet_NaN();
  int64_t samples_measured = 0, samples_invalid = 0, ticks_moving = 0;
  int64_t rejected = 0;
  double max_joint_lag_rad = 0;
  double simulated_s = 0, wall_s = 0;
  double rays_per_measurement = 0;
  double worst_ik_error_m = 0;
};

// Summary of recorded ticks (also used for LCM runs and logs).
RunSummary summarise(const std::vector<TickRecord>& ticks);

// The summary as one JSON object (17 significant digits), plus extra
// pre-formatted "key": value pairs.
std::string summary_json(const RunSummary& s, const std::string& extra = "");

// CSV of the ticks (SI units, one row per tick); throws std::runtime_error
// when the file cannot be opened or the write fails.
void write_csv(const std::string& path, const std::vector<TickRecord>& ticks);
// The ticks back from such a CSV (write_csv's 9 significant digits); throws naming the line.
std::vector<TickRecord> read_csv(const std::string& path);

}  // namespace rectify
