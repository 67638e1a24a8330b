// rectify-bench: nanoseconds per rectify_step for 6 joints, with the analytic
// Jacobian callback and with the Jacobian given, beside an Eigen DLS and
// Orocos KDL's ChainIkSolverVel_wdls on the same chain. A program, not a test:
// wall-clock figures are reported, never asserted.
#include <CLI/CLI.hpp>
#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <functional>
#include <string>
#include <vector>

#include "common/cli.hpp"

#ifdef RECTIFY_BENCH_HAVE_KDL
#include <kdl/chain.hpp>
#include <kdl/chainiksolvervel_wdls.hpp>
#include <kdl/chainjnttojacsolver.hpp>
#endif

#include "common/er10l_analytic.h"
#include "rectify/rectify.h"

namespace {

using Clock = std::chrono::steady_clock;

struct Summary {
  double median_ns;
  double p99_ns;
  double mean_ns;
};

// Times each call separately and subtracts the clock's own cost.
Summary time_calls(long calls, const std::function<void(long)>& body, double overhead_ns) {
  std::vector<float> ns(static_cast<size_t>(calls));
  for (long i = 0; i < calls; ++i) {
    const auto t0 = Clock::now();
    body(i);
    const auto t1 = Clock::now();
    ns[static_cast<size_t>(i)] =
        static_cast<float>(std::chrono::duration<double, std::nano>(t1 - t0).count() - overhead_ns);
  }
  double sum = 0;
  for (float v : ns) sum += v;
  std::sort(ns.begin(), ns.end());
  return {ns[ns.size() / 2], ns[static_cast<size_t>(0.99 * static_cast<double>(ns.size()))],
          sum / static_cast<double>(ns.size())};
}

double clock_overhead_ns(long calls) {
  std::vector<float> ns(static_cast<size_t>(calls));
  for (long i = 0; i < calls; ++i) {
    const auto t0 = Clock::now();
    const auto t1 = Clock::now();
    ns[static_cast<size_t>(i)] = static_cast<float>(std::chrono::duration<double, std::nano>(t1 - t0).count());
  }
  std::sort(ns.begin(), ns.end());
  return ns[ns.size() / 2];
}

// A weld-like pose away from singularities.
const double kHome[6] = {0.1, -0.35, 0.55, 0.2, -0.7, 0.3};

double g_given_jacobian[36];
int given_jacobian(void*, const double*, int n, double* jac) {
  if (n != 6) return -1;
  std::memcpy(jac, g_given_jacobian, sizeof g_given_jacobian);
  return 0;
}

int er10l_fk(void* /*user*/, const double* q, int /*n*/, double position[3], double rotation[9]) {
  er10l_forward(q, position, rotation);
  return 0;
}

enum class BenchMode { pi, predictive, seam };

struct StepBench {
  rectify_controller ctl{};
  rectify_step_input in{};
  rectify_step_output out{};
  rectify_measurement m{};

  int64_t latency_us = 1000;
  bool moving = false;  // the seam model: the program moves on (J1 at 2e-5 rad per tick, ~5 mm/s)

  explicit StepBench(rectify_jacobian_fn jac, bool predictive = false, BenchMode mode = BenchMode::pi) {
    rectify_config cfg;
    rectify_config_default(&cfg, 6);
    cfg.jacobian = jac;
    cfg.kp[1] = cfg.kp[2] = 0.2;
    if (predictive) mode = BenchMode::predictive;
    if (mode != BenchMode::pi) {
      // The paper's loop: samples 120 ms old, measured joints given, 44 ms to effect.
      cfg.mode = mode == BenchMode::seam ? RECTIFY_MODE_SEAM_MODEL : RECTIFY_MODE_PREDICTIVE;
      cfg.actuator_delay_us = 44000;
      latency_us = 120000;
      in.has_measured = 1;
    }
    if (mode == BenchMode::seam) {
      cfg.forward_kinematics = er10l_fk;
      cfg.seam_sensor_point_m[0] = 0.035;  // 35 mm ahead
      moving = true;
    }
    if (rectify_error e = rectify_init(&ctl, &cfg); e != RECTIFY_OK) {
      std::fprintf(stderr, "error: rectify_init: %s\n", rectify_strerror(e));
      std::exit(rectify::apps::cli::kExitFailure);
    }
    m.valid_mask = RECTIFY_AXIS_Y | RECTIFY_AXIS_Z;
  }
  // One servo tick; every 10th tick also a measurement (25 Hz at 250 Hz), as in use.
  void tick(long i) {
    in.utime = 4000 * (i + 1);
    for (int j = 0; j < 6; ++j) {
      in.programmed[j] =
          kHome[j] + (moving ? (j == 0 ? 2e-5 * static_cast<double>(i) : 0.0) : 1e-6 * static_cast<double>(i % 1000));
      in.measured[j] = in.programmed[j] + out.correction[j];
    }
    rectify_step(&ctl, &in, &out);
  }
  void measure(long i, int64_t offset_us = 0) {
    m.capture_utime = 4000 * (i + 1) - latency_us + offset_us;
    m.seq = static_cast<uint32_t>(m.seq + 1);
    m.x_error[1] = 1e-4 * std::sin(1e-3 * static_cast<double>(i));
    m.x_error[2] = -5e-5;
    rectify_submit_measurement(&ctl, &m);
  }
};

void print_row(const char* name, const Summary& s) {
  std::printf("  %-52s %9.0f %9.0f %9.0f\n", name, s.median_ns, s.p99_ns, s.mean_ns);
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"rectify-bench: ns per rectify_step (6 joints) beside Eigen and KDL"};
  namespace cli = rectify::apps::cli;
  cli::setup(app, "rectify-bench");
  long calls = 1000000;
  bool skip_reference = false;
  std::string only;
  app.add_option("-n,--calls", calls, "timed calls per case (>= 1000)")->check(cli::InRange(1000, 1e8));
  app.add_flag("--no-reference", skip_reference, "time librectify only (skip Eigen and KDL)");
  app.add_option("--only", only,
                 "run one case only, for instruction counting: callback, given, measure, predictive, "
                 "predictive-measure or seam")
      ->check(CLI::IsMember({"callback", "given", "measure", "predictive", "predictive-measure", "seam"}));
  if (auto rc = cli::parse_cli(app, argc, argv)) return *rc;
  if (!only.empty()) skip_reference = true;
  auto wanted = [&](const char* name) { return only.empty() || only == name; };

  er10l_jacobian_tool(nullptr, kHome, 6, g_given_jacobian);
  const double overhead = clock_overhead_ns(200000);
  std::printf("rectify-bench %s: %ld calls per case, clock overhead %.0f ns subtracted\n", rectify_version(), calls,
              overhead);
  std::printf("  %-52s %9s %9s %9s\n", "case", "median", "p99", "mean");

  if (wanted("callback")) {
    StepBench b(er10l_jacobian_tool);
    for (long i = 0; i < 10000; ++i) {
      if (i % 10 == 0) b.measure(i);
      b.tick(i);
    }
    print_row("rectify_step, analytic Jacobian callback (ns)", time_calls(
                                                                   calls,
                                                                   [&](long i) {
                                                                     if (i % 10 == 0) b.measure(i + 10000);
                                                                     b.tick(i + 10000);
                                                                   },
                                                                   overhead));
    if (b.out.state != RECTIFY_STATE_TRACKING)
      std::fprintf(stderr, "warning: state %s\n", rectify_state_name(b.out.state));
  }
  if (wanted("given")) {
    StepBench b(given_jacobian);
    for (long i = 0; i < 10000; ++i) {
      if (i % 10 == 0) b.measure(i);
      b.tick(i);
    }
    print_row("rectify_step, Jacobian given (memcpy callback) (ns)", time_calls(
                                                                         calls,
                                                                         [&](long i) {
                                                                           if (i % 10 == 0) b.measure(i + 10000);
                                                                           b.tick(i + 10000);
                                                                         },
                                                                         overhead));
  }
  if (wanted("measure")) {
    StepBench b(given_jacobian);
    print_row("rectify_submit_measurement (ns)", time_calls(
                                                     calls, [&](long i) { b.measure(i); }, overhead));
  }
  // A controller that tracks (10000 warm-up ticks, a sample every 10th), then the timed ticks.
  const auto tracking = [&](const char* name, BenchMode mode) {
    StepBench b(er10l_jacobian_tool, false, mode);
    for (long i = 0; i < 10000; ++i) {
      if (i % 10 == 0 && i >= 30) b.measure(i);
      b.tick(i);
    }
    print_row(name, time_calls(
                        calls,
                        [&](long i) {
                          if (i % 10 == 0) b.measure(i + 10000);
                          b.tick(i + 10000);
                        },
                        overhead));
    if (b.out.state != RECTIFY_STATE_TRACKING)
      std::fprintf(stderr, "warning: state %s\n", rectify_state_name(b.out.state));
  };
  if (wanted("predictive")) tracking("rectify_step, PREDICTIVE, analytic Jacobian (ns)", BenchMode::predictive);
  if (wanted("seam")) tracking("rectify_step, SEAM_MODEL 35 mm ahead, analytic (ns)", BenchMode::seam);
  if (wanted("predictive-measure")) {
    // Each sample 120 ms old: the history scan walks back 30 entries.
    // Ten samples per step (distinct captures), so every call is an accepted one.
    StepBench b(given_jacobian, true);
    for (long i = 0; i < 300; ++i) b.tick(i);
    long k = 299;
    print_row("rectify_submit_measurement, PREDICTIVE (ns)", time_calls(
                                                                 calls,
                                                                 [&](long i) {
                                                                   if (i % 10 == 0) b.tick(++k);
                                                                   b.measure(k, 100 * (i % 10));
                                                                 },
                                                                 overhead));
  }
  if (only.empty()) {
    double jac[36];
    volatile double sink = 0;
    print_row("analytic Jacobian callback alone (ns)", time_calls(
                                                           calls,
                                                           [&](long i) {
                                                             double q[6];
                                                             for (int j = 0; j < 6; ++j)
                                                               q[j] = kHome[j] + 1e-6 * static_cast<double>(i % 1000);
                                                             er10l_jacobian_tool(nullptr, q, 6, jac);
                                                             sink = sink + jac[7];
                                                           },
                                                           overhead));
  }
  if (!skip_reference) {
    Eigen::Matrix<double, 6, 6> J = Eigen::Map<const Eigen::Matrix<double, 6, 6>>(g_given_jacobian);
    Eigen::Matrix<double, 6, 1> c, dq;
    volatile double sink = 0;
    print_row("reference: Eigen 6x6 DLS via LLT, J given (ns)",
              time_calls(
                  calls,
                  [&](long i) {
                    c.setConstant(1e-4 + 1e-12 * static_cast<double>(i % 7));
                    const Eigen::Matrix<double, 6, 6> A =
                        J * J.transpose() + 1e-6 * Eigen::Matrix<double, 6, 6>::Identity();
                    dq = J.transpose() * A.llt().solve(c);
                    sink = sink + dq[0];
                  },
                  overhead));
#ifdef RECTIFY_BENCH_HAVE_KDL
    KDL::Chain chain;
    const KDL::Vector origins[6] = {{0, 0, 0.430}, {0.180, 0, 0}, {0, 0, 0.580},
                                    {0, 0, 0.160}, {0.640, 0, 0}, {0.116, 0, 0}};
    const KDL::Vector axes[6] = {{0, 0, 1}, {0, -1, 0}, {0, -1, 0}, {1, 0, 0}, {0, -1, 0}, {1, 0, 0}};
    for (int j = 0; j < 6; ++j) {
      chain.addSegment(KDL::Segment(KDL::Joint(KDL::Joint::None), KDL::Frame(origins[j])));
      chain.addSegment(KDL::Segment(KDL::Joint(KDL::Vector::Zero(), axes[j], KDL::Joint::RotAxis)));
    }
    KDL::ChainJntToJacSolver jac_solver(chain);
    KDL::ChainIkSolverVel_wdls ik(chain, 1e-5, 150);
    ik.setLambda(0.0);
    KDL::JntArray q(6), qdot(6);
    KDL::Jacobian kj(6);
    KDL::Twist twist(KDL::Vector(0, 1e-4, -5e-5), KDL::Vector::Zero());
    for (int j = 0; j < 6; ++j) q(j) = kHome[j];
    volatile double sink2 = 0;
    print_row("reference: KDL ChainJntToJacSolver::JntToJac (ns)", time_calls(
                                                                       calls / 4,
                                                                       [&](long) {
                                                                         jac_solver.JntToJac(q, kj);
                                                                         sink2 = sink2 + kj(0, 0);
                                                                       },
                                                                       overhead));
    print_row("reference: KDL ChainIkSolverVel_wdls::CartToJnt (ns)", time_calls(
                                                                          calls / 4,
                                                                          [&](long) {
                                                                            ik.CartToJnt(q, twist, qdot);
                                                                            sink2 = sink2 + qdot(0);
                                                                          },
                                                                          overhead));
#else
    std::printf("  (KDL not found at build time: reference skipped)\n");
#endif
  }
  std::printf("Instruction counts (stable on a shared machine): scripts/bench-callgrind.sh\n");
  return 0;
}
