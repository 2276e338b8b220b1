#include "forecast_runner.hpp"

#include <spdlog/spdlog.h>

namespace occ4d::server {

ForecastRunner::ForecastRunner(Occ4dServer& server, std::unique_ptr<forecast::Forecaster> forecaster)
    : server_(server), forecaster_(std::move(forecaster)) {
  server_.setObservationHandler([this](const std::string& source, uint64_t seq, ObservedFrame frame) {
    onObservation(source, seq, std::move(frame));
  });
}

ForecastRunner::~ForecastRunner() { stop(); }

Status ForecastRunner::start() {
  thread_ = std::thread([this] { run(); });
  return Status::success();
}

void ForecastRunner::stop() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
}

namespace {
// Sources whose observation history is kept; past this the least recently observed one is
// forgotten, so thousands of source ids cannot grow memory (each history holds whole frames).
constexpr size_t kMaxSources = 64;
}  // namespace

void ForecastRunner::onObservation(const std::string& source, uint64_t seq, ObservedFrame frame) {
  {
    std::lock_guard lock(mutex_);
    if (!history_.count(source) && history_.size() >= kMaxSources) {
      auto least = last_observed_.begin();
      for (auto c = last_observed_.begin(); c != last_observed_.end(); ++c)
        if (c->second < least->second) least = c;
      history_.erase(least->first);
      pending_.erase(least->first);
      forecasts_made_.erase(least->first);
      if (last_source_ == least->first) last_source_.clear();
      last_observed_.erase(least);
    }
    last_observed_[source] = ++observation_clock_;
    auto& h = history_[source];
    if (!h.empty() && frame.stamp <= h.back().stamp) {
      // Out of order or repeated: a forecaster needs strictly increasing stamps; start over.
      spdlog::warn(
          "observation {} of '{}' at {:.3f} s is not newer than the last one ({:.3f} s); history restarted",
          seq, printableId(source), frame.stamp, h.back().stamp);
      h.clear();
    }
    h.push_back(std::move(frame));
    while (h.size() > size_t(server_.config().forecast_history)) h.pop_front();
    pending_[source] = seq;
    last_source_ = source;
  }
  cv_.notify_one();
}

std::vector<ObservedFrame> ForecastRunner::latestHistory() const {
  std::lock_guard lock(mutex_);
  auto it = history_.find(last_source_);
  if (it == history_.end()) return {};
  return {it->second.begin(), it->second.end()};
}

void ForecastRunner::run() {
  const forecast::Horizon horizon{uint32_t(server_.config().forecast_horizon), server_.config().map.layer_dt};
  for (;;) {
    std::string source;
    uint64_t seq = 0;
    std::vector<ObservedFrame> history;
    {
      std::unique_lock lock(mutex_);
      cv_.wait(lock, [this] { return stopping_ || !pending_.empty(); });
      if (stopping_) return;
      auto it = pending_.begin();
      source = it->first;
      seq = it->second;
      pending_.erase(it);
      const auto h = history_.find(source);
      if (h == history_.end() || h->second.empty()) continue;
      history.assign(h->second.begin(), h->second.end());
    }
    // Whatever escapes one forecast is counted and the runner goes on with the next one.
    try {
      forecast::ForecastResult result;
      const auto t0 = std::chrono::steady_clock::now();
      const forecast::Status st =
          forecaster_->forecast(history, ActionCondition{}, horizon, history.back().grid, result);
      const double ms =
          std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      if (!st.ok()) {
        spdlog::warn("forecaster '{}' refused the history of '{}': {}", forecaster_->name(),
                     printableId(source), st.message);
        continue;
      }
      server_.stats().forecast_ms.add(ms);
      // What the newest observation did not see, the forecast cannot know either: every step keeps
      // that observation's mask, so unobserved space stays unknown in every future layer too (the
      // voxels a step reports count as observed whatever the mask). No mask: the whole grid.
      if (result.frame.grid == history.back().grid)
        for (ForecastStep& step : result.frame.steps)
          step.occupancy.observed_mask = history.back().occupancy.observed_mask;
      result.frame.source_id = source + "/" + std::string(forecaster_->name());
      {
        std::lock_guard lock(mutex_);
        result.frame.sequence = forecasts_made_[source]++;
      }
      static_cast<void>(server_.ingestForecast(result.frame));  // a refusal is counted and logged there
      spdlog::debug("forecast from observation {} of '{}' ({} frames of history) in {:.1f} ms", seq,
                    printableId(source), history.size(), ms);
    } catch (const std::exception& e) {
      server_.countRejected(Validation::fail(RejectReason::kInternalError,
                                             std::string("forecaster '") + std::string(forecaster_->name()) +
                                                 "' failed: " + e.what()),
                            "observation", source, seq);
    }
  }
}

}  // namespace occ4d::server
