#include "rectify_control/settings.hpp"

#include <sstream>

namespace rectify::control {

std::string check_gains(double kp, double ki_per_sample) {
  std::ostringstream os;
  if (!(kp > kKpMin && kp <= kKpMax))
    os << "kp: must be in (" << kKpMin << ", " << kKpMax << "] (got " << kp << ")";
  else if (!(ki_per_sample >= kKiPerSampleMin && ki_per_sample <= kKiPerSampleMax))
    os << "ki_per_sample: must be in [" << kKiPerSampleMin << ", " << kKiPerSampleMax << "] (got " << ki_per_sample
       << ")";
  return os.str();
}

}  // namespace rectify::control
