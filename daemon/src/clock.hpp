// The daemon's time source: the clocks it reads and the waits it blocks in, so that its logic
// (slots, catch-up, underruns, stream timeouts) runs on the real clocks in the daemon and on a
// manual clock in tests (tests/daemon/manual_clock.hpp), where every deadline is met exactly.
#pragma once

#include <poll.h>  // pollfd, nfds_t

#include <cstdint>  // int64_t
#include <memory>   // std::unique_ptr

namespace pinarrayd {

// One thread's wait: until an absolute time on its clock, or until one of a few file
// descriptors is readable, whichever comes first.
class Waiter {
 public:
  virtual ~Waiter() = default;
  // Block until deadline_ns (the clock's mono_ns()) has passed or one of fds[0..n) is readable
  // (n <= kMaxFds); revents is set on return. True when the deadline passed (fds may be
  // readable as well).
  static constexpr nfds_t kMaxFds = 7;
  virtual bool wait(int64_t deadline_ns, pollfd* fds, nfds_t n) = 0;
};

class Clock {
 public:
  virtual ~Clock() = default;
  virtual int64_t mono_ns() const = 0;  // CLOCK_MONOTONIC, ns
  virtual int64_t real_ns() const = 0;  // CLOCK_REALTIME, ns (plan_t.start_utime, utimes)
  // A waiter for one thread. It takes part in the clock from its creation to its destruction:
  // a manual clock waits for every live waiter to block before it moves time on, so create it
  // before the thread that waits in it starts, and destroy it once that thread has ended.
  virtual std::unique_ptr<Waiter> make_waiter() = 0;
};

// CLOCK_MONOTONIC / CLOCK_REALTIME; waits on an absolute timerfd (no timer slack) with poll.
Clock& system_clock();

}  // namespace pinarrayd
