// The controller side of a run: program playback plus librectify, driven by
// joint states and seam samples. The in-process loop and the
// rectify-controller process both use this, so the control math has one
// home. It reads only message timestamps, never a clock.
#pragma once

#include <Eigen/Core>
#include <cstdint>

#include "rectify/rectify.h"
#include "rectify_sim/kinematics.hpp"
#include "rectify_sim/laser_sensor.hpp"
#include "rectify_sim/program.hpp"
#include "rectify_sim/scenario.hpp"

namespace rectify::sim {

struct CommandSample {
  int64_t tick = 0;
  int64_t utime = 0;          // time of the joint state this answers = when it takes effect
  Eigen::VectorXd commanded;  // rad
  Eigen::VectorXd programmed;
  Eigen::VectorXd correction;
  rectify_step_output out{};
  rectify_error error = RECTIFY_OK;
};

rectify_config controller_config(const ControllerSettings& c, const SensorSettings& sensor,
                                  const RobotSettings& robot, const Chain& chain);

class ControllerCore {
 public:
  // `chain` (base -> tool point) must outlive the core.
  ControllerCore(const Scenario& scenario, const Chain& chain);

  // A seam sample as the sensor reported it; axes the scenario does not
  // correct are masked off. Returns librectify's verdict.
  rectify_error on_seam(int64_t capture_utime, int64_t seq, uint32_t valid_mask, const double offset[6]);
  rectify_error on_seam(const SeamMeasurement& m) {
    return on_seam(m.capture_utime, m.seq, m.valid_mask, m.offset);
  }
  // The joint state of servo tick `tick`; computes that tick's command.
  const CommandSample& on_joint_state(int64_t tick, int64_t utime, const Eigen::VectorXd& measured);

  rectify_error set_gains(double kp, double ki_per_s);
  // Per task axis (x y z rx ry rz), ki in 1/s.
  rectify_error set_gains(const double kp[6], const double ki_per_s[6]);
  // Before the first joint state: continue from the joints the robot holds now.
  rectify_error resume(const Eigen::VectorXd& programmed, const Eigen::VectorXd& measured);
  rectify_error set_enabled(bool enabled);

  ProgramPlayer& program() { return program_; }
  const rectify_controller& controller() const { return ctl_; }
  const CommandSample& last() const { return last_; }

 private:
  const Chain& chain_;
  ProgramPlayer program_;
  uint32_t axes_;
  rectify_controller ctl_{};
  CommandSample last_;
};

}  // namespace rectify::sim
