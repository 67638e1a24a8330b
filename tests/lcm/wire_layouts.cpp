// Prints the wire layouts of apps/common/lcm_wire.hpp, one field a line
// ("type field prim dims", dims "-" for a scalar, a number for a fixed-size
// array, a field name for a variable one), for check_wire_layouts.py to
// compare with what lcm-gen made of the .lcm files.
#include <cstdio>

#include "common/lcm_wire.hpp"

namespace {

const char* prim_name(rectify::apps::wire::Prim p) {
  using rectify::apps::wire::Prim;
  switch (p) {
    case Prim::kInt8:
      return "int8";
    case Prim::kInt16:
      return "int16";
    case Prim::kInt32:
      return "int32";
    case Prim::kInt64:
      return "int64";
    case Prim::kFloat:
      return "float";
    case Prim::kDouble:
      return "double";
    case Prim::kString:
      return "string";
  }
  return "?";
}

template <class T>
void print(const char* type) {
  for (const auto& f : rectify::apps::wire::kLayout<T>) {
    std::printf("%s %s %s ", type, f.name, prim_name(f.prim));
    if (f.count_of)
      std::printf("%s", f.count_of);
    else if (f.fixed_count == 1 && f.max_value < 0)
      std::printf("-");
    else if (f.max_value >= 0)
      std::printf("- length<=%d", f.max_value);
    else
      std::printf("%d", f.fixed_count);
    std::printf("\n");
  }
}

}  // namespace

int main() {
  print<rectify::joint_command_t>("joint_command_t");
  print<rectify::joint_state_t>("joint_state_t");
  print<rectify::rectify_params_t>("rectify_params_t");
  print<rectify::rectify_status_t>("rectify_status_t");
  print<rectify::robot_state_t>("robot_state_t");
  print<rectify::seam_offset_t>("seam_offset_t");
  print<rectify::sim_truth_t>("sim_truth_t");
  return 0;
}
