// rectify-experiment's batch: every run of a plan on a pool of worker
// threads, longest first, with a progress bar on stderr.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "experiment.hpp"
#include "runner.hpp"

namespace rectify::experiment {

struct RunOutcome {
  rectify::RunSummary summary;
  std::vector<rectify::TickRecord> ticks;  // kept for the Fig. 5 pair only
  std::string error;
};

class Batch {
 public:
  Batch(const rectify::Scenario& base, const Plan& plan, int jobs, bool show_progress, const LcmOptions& lcm);

  // Runs everything; returns the wall time (s).
  double run();

  std::vector<RunOutcome>& outcomes() { return outcomes_; }

 private:
  void work();
  void draw(std::size_t done, double elapsed, bool finished) const;

  const rectify::Scenario& base_;
  const Plan& plan_;
  const int jobs_;
  const bool show_;
  const LcmOptions& lcm_;
  bool is_tty_ = false;
  std::vector<RunOutcome> outcomes_;
  std::unique_ptr<std::atomic<double>[]> fraction_;
  std::vector<std::size_t> order_;
  double total_work_ = 0;
  std::atomic<std::size_t> next_{0};
  std::mutex mutex_;
  std::condition_variable done_cv_;
  std::size_t done_ = 0;
};

}  // namespace rectify::experiment
