// The controller side of a cell: librectify configured from the controller
// settings and stepped once per servo tick with the joints programmed for
// that tick (from ProgramPlayer, or from the robot itself in bridge mode)
// and the measured ones. The in-process loop and the rectify-controller
// process both use this, so the control math has one home. It reads only
// message timestamps, never a clock.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <limits>

#include "rectify/rectify.h"
#include "rectify_control/kinematics.hpp"
#include "rectify_control/robot_link.hpp"
#include "rectify_control/settings.hpp"

namespace rectify::control {

struct CommandSample {
  int64_t tick = 0;
  int64_t utime = 0;          // time of the joint state this answers = when it takes effect
  Eigen::VectorXd commanded;  // rad
  Eigen::VectorXd programmed;
  Eigen::VectorXd correction;
  rectify_step_output out{};
  rectify_error error = RECTIFY_OK;
};

// librectify's configuration from the settings, the measurement frame being
// the chain's tip (or `sensor`, the tip with a mount, when given).
rectify_config controller_config(const ControllerSettings& c, const LaserSensorParams& sensor,
                                 const RobotSettings& robot, const Chain& chain,
                                 const MountedSensor* mounted = nullptr);

// The command-to-effect delay, s: actuator_delay_s, or when automatic (< 0)
// the robot's command lag plus one servo period.
double actuator_delay_s(const ControllerSettings& c, const RobotSettings& robot);

// The following-error watchdog's bound at the tool point, m (0: off):
// max_following_error_m, or when automatic (< 0) three times the most a robot
// that follows can lag its commands (one per-step bound each servo period of
// the actuator delay), and at least 1 mm.
double following_error_bound_m(const ControllerSettings& c, const RobotSettings& robot);

// The controller process's FollowingWatchdog: that bound; still = a tool
// step under a tenth of the per-step bound, for the actuator delay's servo
// periods (a robot that follows starts moving within its delay).
FollowingConfig following_config(const ControllerSettings& c, const RobotSettings& robot);

class ControllerCore {
 public:
  // `chain` (base -> tool point) must outlive the core. `mount`: the
  // measurement frame relative to the chain's tip (identity: the tip itself,
  // as the simulated cell's sensor frame is).
  ControllerCore(const ControllerSettings& controller, const LaserSensorParams& sensor, const RobotSettings& robot,
                 const Chain& chain, const Eigen::Isometry3d& mount = Eigen::Isometry3d::Identity());
  ControllerCore(const ControllerCore&) = delete;
  ControllerCore& operator=(const ControllerCore&) = delete;

  // A seam sample as the sensor reported it; axes the settings do not
  // correct are masked off. Returns librectify's verdict.
  rectify_error on_seam(int64_t capture_utime, int64_t seq, uint32_t valid_mask, const double offset[6]);
  // Servo tick `tick`: the joints programmed for it and the ones measured
  // (empty: none), and the path distance of the programmed point, m (NaN:
  // not known; the seam-model mode then takes the programmed tool point's
  // arc length); computes that tick's command. Before a good command the
  // sample's commanded joints are the programmed ones (check its error).
  const CommandSample& step(int64_t tick, int64_t utime, const Eigen::VectorXd& programmed,
                            const Eigen::VectorXd& measured,
                            double path_distance_m = std::numeric_limits<double>::quiet_NaN());

  rectify_error set_gains(double kp, double ki_per_s);
  // Per task axis (x y z rx ry rz), ki in 1/s.
  rectify_error set_gains(const double kp[6], const double ki_per_s[6]);
  // Before the first step: continue from the joints the robot holds now.
  rectify_error resume(const Eigen::VectorXd& programmed, const Eigen::VectorXd& measured);
  rectify_error set_enabled(bool enabled);

  const rectify_controller& controller() const { return ctl_; }
  const CommandSample& last() const { return last_; }
  int dof() const { return chain_.dof(); }

 private:
  const Chain& chain_;
  MountedSensor mounted_;
  uint32_t axes_;
  rectify_controller ctl_{};
  CommandSample last_;
};

// librectify's counters (uint32, one controller's, from its init) as totals
// over the controllers a process runs one after another (each take-over
// builds a fresh one) and past the counters' wrap at 2^32: update() with the
// live controller's counters at least once per 2^32 counts of any of them,
// and before it is replaced, then restart().
class StatsTotals {
 public:
  // Adds what each counter moved since the last update (modulo 2^32).
  void update(const rectify_stats& now);
  // The live controller is replaced by a fresh one, whose counters start at 0.
  void restart() { last_ = rectify_stats{}; }

  int64_t measurements_accepted = 0, measurements_empty = 0, steps = 0, kinematics_faults = 0, servo_gaps = 0,
          command_step_limited = 0, seq_resyncs = 0, seam_points = 0, seam_overflows = 0, seam_unplaced = 0;
  int64_t rejected[RECTIFY_E_COUNT_] = {};

 private:
  rectify_stats last_{};
};

}  // namespace rectify::control
