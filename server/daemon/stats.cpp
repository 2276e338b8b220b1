#include "stats.hpp"

#include <algorithm>

namespace occ4d::server {

void LatencyWindow::add(double ms) {
  std::lock_guard lock(mutex_);
  samples_[next_] = ms;
  next_ = (next_ + 1) % samples_.size();
  ++count_;
  last_ = ms;
  sum_ += ms;
}

double LatencyWindow::percentile(double q) const {
  std::vector<double> v;
  {
    std::lock_guard lock(mutex_);
    const size_t n = size_t(std::min<uint64_t>(count_, samples_.size()));
    v.assign(samples_.begin(), samples_.begin() + long(n));
  }
  if (v.empty()) return 0.0;
  const size_t i = std::min(v.size() - 1, size_t(q * double(v.size() - 1) + 0.5));
  std::nth_element(v.begin(), v.begin() + long(i), v.end());
  return v[i];
}

double LatencyWindow::last() const {
  std::lock_guard lock(mutex_);
  return last_;
}

double LatencyWindow::mean() const {
  std::lock_guard lock(mutex_);
  return count_ ? sum_ / double(count_) : 0.0;
}

double LatencyWindow::sum() const {
  std::lock_guard lock(mutex_);
  return sum_;
}

uint64_t LatencyWindow::count() const {
  std::lock_guard lock(mutex_);
  return count_;
}

}  // namespace occ4d::server
