// The fusion's parallel loops, in one place. oneTBB runs them; under ThreadSanitizer they run on
// std::threads joined by the caller instead, because libtbb is not instrumented: TSan cannot see
// the hand-off between TBB's workers and the caller, and would report every result read after a
// loop as a race (and, suppressed, would hide real races in the loop bodies). With std::thread
// the joins are visible, so what the bodies share is checked.
#pragma once

#include <algorithm>
#include <cstddef>
#include <exception>
#include <thread>
#include <vector>

#if defined(__SANITIZE_THREAD__)
#define OCC4D_PARALLEL_WITH_STD_THREADS 1
#else
#include <tbb/blocked_range.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#endif

namespace occ4d::server::detail {

/// Calls body(begin, end) over disjoint ranges covering [0, n), ranges of at least `grain`
/// items where n allows, on at most `threads` threads (the caller's included). The first
/// exception a range throws is rethrown here after every range has ended.
template <typename RangeBody>
void parallelRanges(size_t n, size_t grain, int threads, RangeBody&& body) {
  if (n == 0) return;
  if (threads <= 1 || n <= grain) {
    body(size_t(0), n);
    return;
  }
#if defined(OCC4D_PARALLEL_WITH_STD_THREADS)
  const size_t k = std::min(size_t(threads), (n + grain - 1) / grain);
  std::vector<std::exception_ptr> errors(k);
  auto run = [&](size_t t) {
    try {
      body(n * t / k, n * (t + 1) / k);
    } catch (...) {
      errors[t] = std::current_exception();
    }
  };
  std::vector<std::thread> pool;
  for (size_t t = 1; t < k; ++t) pool.emplace_back(run, t);
  run(0);
  for (std::thread& th : pool) th.join();
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
#else
  tbb::global_control limit(tbb::global_control::max_allowed_parallelism, size_t(threads));
  tbb::parallel_for(tbb::blocked_range<size_t>(0, n, std::max<size_t>(grain, 1)),
                    [&](const tbb::blocked_range<size_t>& r) { body(r.begin(), r.end()); });
#endif
}

/// Calls body(i) for every i in [0, n), on at most `threads` threads.
template <typename Body>
void parallelFor(size_t n, int threads, Body&& body) {
  parallelRanges(n, 1, threads, [&](size_t b, size_t e) {
    for (size_t i = b; i < e; ++i) body(i);
  });
}

}  // namespace occ4d::server::detail
