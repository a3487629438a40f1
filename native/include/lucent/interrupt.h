// Progress reporting and cancellation for long operations (after OpenVDB's "interrupter").
//
// Contract: only the thread that called into the core calls poll(), and only at chunk boundaries,
// so an implementation may call back into Python there. Worker threads read cancelled() only.
#pragma once

#include <atomic>
#include <exception>
#include <mutex>

#include "lucent/errors.h"

namespace lucent {

class Interrupter {
 public:
  virtual ~Interrupter() = default;
  // fraction in [0,1] of the current operation; return true to cancel.
  virtual bool poll(double fraction) {
    (void)fraction;
    return false;
  }
};

// Shared state for one parallel region: the calling thread polls, every thread checks the flag,
// and the first exception thrown inside the region is kept and rethrown after it ends
// (no exception may escape an OpenMP region).
class RegionGuard {
 public:
  explicit RegionGuard(Interrupter* interrupter) : interrupter_(interrupter) {}

  // Call from the calling (master) thread only, inside the region or out of it: an exception the
  // interrupter throws (a progress callback that raised, or returned something that is not a bool)
  // is kept like one from run(), never let out, since poll() is often called outside run().
  void poll(double fraction) noexcept {
    if (!interrupter_ || stop_.load(std::memory_order_relaxed)) return;
    try {
      if (interrupter_->poll(fraction)) {
        cancelled_ = true;
        stop_.store(true, std::memory_order_relaxed);
      }
    } catch (...) {
      keep(std::current_exception());
    }
  }
  bool stopped() const { return stop_.load(std::memory_order_relaxed); }

  // Run f, capturing any exception instead of letting it leave the region.
  template <class F>
  void run(F&& f) noexcept {
    if (stopped()) return;
    try {
      f();
    } catch (...) {
      keep(std::current_exception());
    }
  }

  // After the region: rethrow the captured exception, or Cancelled.
  void rethrow() {
    if (error_) std::rethrow_exception(error_);
    if (cancelled_) throw Cancelled();
  }

 private:
  void keep(std::exception_ptr e) noexcept {
    std::lock_guard<std::mutex> lock(mutex_);
    if (!error_) error_ = std::move(e);
    stop_.store(true, std::memory_order_relaxed);
  }

  Interrupter* interrupter_;
  std::atomic<bool> stop_{false};
  bool cancelled_ = false;
  std::mutex mutex_;
  std::exception_ptr error_;
};

// Serial helper: poll and throw Cancelled at once.
inline void check_interrupt(Interrupter* interrupter, double fraction) {
  if (interrupter && interrupter->poll(fraction)) throw Cancelled();
}

}  // namespace lucent
