// The system clock: CLOCK_MONOTONIC and CLOCK_REALTIME, absolute timerfd waits.
#include "clock.hpp"

#include <sys/timerfd.h>  // timerfd_create, timerfd_settime, TFD_TIMER_ABSTIME
#include <unistd.h>       // read, close

#include <cerrno>        // errno, EINTR
#include <stdexcept>     // std::invalid_argument
#include <system_error>  // std::system_error

#include "bus.hpp"  // mono_ns, real_ns, sleep_until_mono

namespace pinarrayd {

namespace {

class TimerfdWaiter : public Waiter {
 public:
  TimerfdWaiter() : fd_(timerfd_create(CLOCK_MONOTONIC, TFD_NONBLOCK | TFD_CLOEXEC)) {
    if (fd_ < 0) throw std::system_error(errno, std::generic_category(), "timerfd_create");
  }
  ~TimerfdWaiter() override { close(fd_); }
  TimerfdWaiter(const TimerfdWaiter&) = delete;
  TimerfdWaiter& operator=(const TimerfdWaiter&) = delete;

  bool wait(int64_t deadline_ns, pollfd* fds, nfds_t n) override {
    for (nfds_t i = 0; i < n; ++i) fds[i].revents = 0;
    itimerspec its{};
    its.it_value.tv_sec = static_cast<time_t>(deadline_ns / 1000000000LL);
    its.it_value.tv_nsec = static_cast<long>(deadline_ns % 1000000000LL);
    if (deadline_ns <= 0 || timerfd_settime(fd_, TFD_TIMER_ABSTIME, &its, nullptr) != 0) {
      return true;  // a time at or before the clock's start has passed
    }
    // The timer first, then the caller's descriptors (the wake and LCM fds).
    if (n > kMaxFds) throw std::invalid_argument("Waiter::wait: more than kMaxFds descriptors");
    pollfd p[kMaxFds + 1];
    p[0] = {fd_, POLLIN, 0};
    for (nfds_t i = 0; i < n; ++i) p[i + 1] = fds[i];
    while (poll(p, n + 1, -1) < 0) {
      if (errno != EINTR) {
        sleep_until_mono(deadline_ns);  // keep the deadline even if poll cannot wait
        return true;
      }
    }
    for (nfds_t i = 0; i < n; ++i) fds[i].revents = p[i + 1].revents;
    if (p[0].revents & POLLIN) {
      uint64_t v = 0;
      (void)!read(fd_, &v, sizeof(v));
      return true;
    }
    return pinarrayd::mono_ns() >= deadline_ns;
  }

 private:
  int fd_;
};

class SystemClock : public Clock {
 public:
  int64_t mono_ns() const override { return pinarrayd::mono_ns(); }
  int64_t real_ns() const override { return pinarrayd::real_ns(); }
  std::unique_ptr<Waiter> make_waiter() override { return std::make_unique<TimerfdWaiter>(); }
};

}  // namespace

Clock& system_clock() {
  static SystemClock c;
  return c;
}

}  // namespace pinarrayd
