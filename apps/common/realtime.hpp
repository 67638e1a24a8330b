// The real-time knobs of the LCM processes (rectify-sim, rectify-controller):
// SCHED_FIFO priority, locked memory and CPU affinity, each asked for by a
// flag and applied where the system permits. Where it does not (no
// CAP_SYS_NICE, an RLIMIT_MEMLOCK too small, a CPU not in the set), the
// process says which and why on stderr and goes on without it: a bench or a
// laptop must still run, and the summary says what was in effect.
//
// Also: sleeping to an absolute deadline on CLOCK_MONOTONIC (no drift from
// relative sleeps), and a lateness record (count, worst, p99) that keeps no
// per-tick history, so a day's run costs no memory.
//
//   RealtimeOptions rt;
//   add_realtime_flags(app, rt);                         // --rt-priority, --lock-memory, --cpu
//   ... parse ...
//   const std::string in_effect = apply_realtime(rt, "rectify-sim");
#pragma once

#include <CLI/CLI.hpp>
#include <sched.h>
#include <sys/mman.h>
#include <sys/resource.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <string>

// AddressSanitizer maps terabytes of shadow memory: locking it all is not an option.
#if defined(__SANITIZE_ADDRESS__)
#define RECTIFY_REALTIME_ASAN 1
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define RECTIFY_REALTIME_ASAN 1
#endif
#endif

namespace rectify::apps {

struct RealtimeOptions {
  int fifo_priority = 0;  // 0: the normal scheduler; 1..99: SCHED_FIFO at this priority
  bool lock_memory = false;
  int cpu = -1;  // -1: any CPU
};

inline void add_realtime_flags(CLI::App& app, RealtimeOptions& rt) {
  auto* g = app.add_option_group("real time", "scheduling (each applied where the system permits, else reported)");
  g->add_option("--rt-priority", rt.fifo_priority,
                "run under SCHED_FIFO at this priority (1-99; needs root, CAP_SYS_NICE or an rtprio limit)")
      ->check(CLI::Range(1, 99));
  g->add_flag("--lock-memory", rt.lock_memory,
              "mlockall: keep every page in RAM (no page fault in the loop; needs RLIMIT_MEMLOCK or root)");
  g->add_option("--cpu", rt.cpu, "pin the process to this CPU (0-based)")->check(CLI::Range(0, CPU_SETSIZE - 1));
}

namespace detail {

// CAP_IPC_LOCK in the initial user namespace (root, not a user namespace's
// root): the memory-lock limit does not apply.
inline bool can_lock_unlimited() {
  std::ifstream uid_map("/proc/self/uid_map");
  long inside = -1, outside = -1, count = -1;
  if (!(uid_map >> inside >> outside >> count) || inside != 0 || outside != 0 || count != 4294967295L) return false;
  std::ifstream status("/proc/self/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("CapEff:", 0) == 0) return (std::stoull(line.substr(7), nullptr, 16) >> 14) & 1u;
  return false;
}

}  // namespace detail

// Applies what `rt` asks; returns what is in effect ("SCHED_FIFO 80, memory
// locked, CPU 1", or "normal scheduling"), and prints on stderr each part the
// system refused, with the reason.
inline std::string apply_realtime(const RealtimeOptions& rt, const char* program) {
  std::string in_effect;
  auto add = [&](const std::string& part) { in_effect += (in_effect.empty() ? "" : ", ") + part; };
  if (rt.cpu >= 0) {
    cpu_set_t set;
    CPU_ZERO(&set);
    CPU_SET(rt.cpu, &set);
    if (sched_setaffinity(0, sizeof set, &set) == 0) {
      add("CPU " + std::to_string(rt.cpu));
    } else {
      std::fprintf(stderr, "%s: --cpu %d not applied: sched_setaffinity: %s (online CPUs: 0-%ld)\n", program, rt.cpu,
                   std::strerror(errno), sysconf(_SC_NPROCESSORS_ONLN) - 1);
    }
  }
#ifdef RECTIFY_REALTIME_ASAN
  if (rt.lock_memory)
    std::fprintf(stderr,
                 "%s: --lock-memory not applied: built with AddressSanitizer, whose shadow memory cannot be locked\n",
                 program);
#else
  if (rt.lock_memory) {
    // MCL_FUTURE only where the limit cannot make a later allocation fail:
    // locked growth beyond RLIMIT_MEMLOCK would be an out-of-memory error.
    rlimit lim{};
    const bool unlimited =
        (getrlimit(RLIMIT_MEMLOCK, &lim) == 0 && lim.rlim_cur == RLIM_INFINITY) || detail::can_lock_unlimited();
    if (mlockall(MCL_CURRENT | (unlimited ? MCL_FUTURE : 0)) == 0) {
      add(unlimited ? "memory locked" : "memory locked (the pages so far: RLIMIT_MEMLOCK is limited)");
    } else {
      std::fprintf(
          stderr, "%s: --lock-memory not applied: mlockall: %s (RLIMIT_MEMLOCK %s; ulimit -l)\n", program,
          std::strerror(errno),
          lim.rlim_cur == RLIM_INFINITY ? "unlimited" : (std::to_string(lim.rlim_cur / 1024) + " KiB").c_str());
    }
  }
#endif
  if (rt.fifo_priority > 0) {
    sched_param p{};
    p.sched_priority = rt.fifo_priority;
    if (sched_setscheduler(0, SCHED_FIFO, &p) == 0) {
      add("SCHED_FIFO " + std::to_string(rt.fifo_priority));
    } else {
      std::fprintf(stderr,
                   "%s: --rt-priority %d not applied: sched_setscheduler(SCHED_FIFO): %s (run as root, or grant "
                   "CAP_SYS_NICE or an rtprio limit in /etc/security/limits.conf); going on with normal scheduling\n",
                   program, rt.fifo_priority, std::strerror(errno));
    }
  }
  return in_effect.empty() ? "normal scheduling" : in_effect;
}

// Sleeps until `deadline` on CLOCK_MONOTONIC (what std::chrono::steady_clock
// reads on Linux), resuming after signals: the period does not drift with
// the loop's own work.
inline void sleep_until_deadline(std::chrono::steady_clock::time_point deadline) {
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(deadline.time_since_epoch()).count();
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(ns / 1000000000);
  ts.tv_nsec = static_cast<long>(ns % 1000000000);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

// How late events were against their deadlines: the count over a budget,
// the worst, and a percentile from a fixed histogram (10 us bins to 100 ms),
// so a run of any length uses the same memory.
class LatenessRecord {
 public:
  explicit LatenessRecord(int64_t budget_us = 0) : budget_us_(budget_us) {}
  void add(int64_t late_us) {
    if (late_us < 0) late_us = 0;
    ++count_;
    if (late_us > budget_us_) ++over_budget_;
    worst_us_ = std::max(worst_us_, late_us);
    ++bins_[std::min<int64_t>(late_us / kBinUs, kBins - 1)];
  }
  int64_t count() const { return count_; }
  int64_t over_budget() const { return over_budget_; }
  int64_t budget_us() const { return budget_us_; }
  int64_t worst_us() const { return worst_us_; }
  // The upper edge of the bin holding the p-quantile (0 without events).
  int64_t percentile_us(double p) const {
    if (count_ == 0) return 0;
    const auto rank = static_cast<int64_t>(p * static_cast<double>(count_ - 1));
    int64_t seen = 0;
    for (int b = 0; b < kBins; ++b) {
      seen += bins_[b];
      if (seen > rank) return std::min<int64_t>((b + 1) * kBinUs, worst_us_);
    }
    return worst_us_;
  }

 private:
  static constexpr int64_t kBinUs = 10;
  static constexpr int kBins = 10000;
  int64_t budget_us_;
  int64_t count_ = 0, over_budget_ = 0, worst_us_ = 0;
  std::array<int64_t, kBins> bins_{};
};

}  // namespace rectify::apps
