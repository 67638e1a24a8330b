#include "batch.hpp"

#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <thread>

namespace rectify::experiment {
namespace {

using Clock = std::chrono::steady_clock;

std::string clock_text(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "--:--";
  const long s = std::lround(seconds);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%ld:%02ld", s / 60, s % 60);
  return buf;
}

}  // namespace

Batch::Batch(const rectify::Scenario& base, const Plan& plan, int jobs, bool show_progress, const LcmOptions& lcm)
    : base_(base),
      plan_(plan),
      jobs_(jobs),
      show_(show_progress),
      lcm_(lcm),
      outcomes_(plan.runs.size()),
      fraction_(new std::atomic<double>[plan.runs.size()]) {
  for (size_t i = 0; i < plan.runs.size(); ++i) fraction_[i] = 0.0;
  // Longest runs first: the pool ends with short runs and little idle time.
  order_.resize(plan.runs.size());
  std::iota(order_.begin(), order_.end(), size_t{0});
  std::stable_sort(order_.begin(), order_.end(),
                   [&](size_t a, size_t b) { return plan.runs[a].expected_sim_s() > plan.runs[b].expected_sim_s(); });
  for (const RunSpec& r : plan.runs) total_work_ += r.expected_sim_s();
}

double Batch::run() {
  const auto t0 = Clock::now();
  std::vector<std::thread> workers;
  for (int w = 0; w < jobs_; ++w) workers.emplace_back([this] { work(); });
  is_tty_ = isatty(STDERR_FILENO) != 0;
  size_t last_reported_decile = 0;
  for (;;) {
    std::unique_lock<std::mutex> lock(mutex_);
    const bool finished =
        done_cv_.wait_for(lock, std::chrono::milliseconds(250), [&] { return done_ == plan_.runs.size(); });
    const size_t done = done_;
    lock.unlock();
    const double elapsed = std::chrono::duration<double>(Clock::now() - t0).count();
    if (show_) {
      const size_t decile = done * 10 / plan_.runs.size();
      if (is_tty_ || decile > last_reported_decile || finished) draw(done, elapsed, finished);
      last_reported_decile = decile;
    }
    if (finished) break;
  }
  for (auto& w : workers) w.join();
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

void Batch::work() {
  for (;;) {
    const size_t k = next_.fetch_add(1);
    if (k >= order_.size()) return;
    const size_t i = order_[k];
    const RunSpec& spec = plan_.runs[i];
    RunOutcome& out = outcomes_[i];
    try {
      const rectify::Scenario s = scenario_for(base_, spec);
      sim::RunResult r = run_one(s, i, lcm_, [&](double f) { fraction_[i] = f; });
      out.summary = r.summary;
      if (spec.keep_ticks) out.ticks = std::move(r.ticks);
    } catch (const std::exception& e) {
      out.error = e.what();
    }
    fraction_[i] = 1.0;
    std::lock_guard<std::mutex> lock(mutex_);
    ++done_;
    done_cv_.notify_all();
  }
}

void Batch::draw(size_t done, double elapsed, bool finished) const {
  double work = 0;
  for (size_t i = 0; i < plan_.runs.size(); ++i) work += fraction_[i] * plan_.runs[i].expected_sim_s();
  const double fraction = std::min(1.0, work / total_work_);
  const double eta = fraction > 0.01 ? elapsed * (1.0 - fraction) / fraction : NAN;
  const int width = 30, filled = static_cast<int>(fraction * width);
  std::fprintf(stderr, "%s  [%.*s%*s] %zu/%zu runs  elapsed %s  ETA %s   ", is_tty_ ? "\r" : "", filled,
               "##############################", width - filled, "", done, plan_.runs.size(),
               clock_text(elapsed).c_str(), finished ? "0:00" : clock_text(eta).c_str());
  if (!is_tty_ || finished) std::fputc('\n', stderr);
  std::fflush(stderr);
}

}  // namespace rectify::experiment
