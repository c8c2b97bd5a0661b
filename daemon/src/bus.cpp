// The shared part of every bus: the resend-on-ENOBUFS loop and the clocks.
#include "bus.hpp"

#include <time.h>  // clock_gettime, clock_nanosleep, CLOCK_MONOTONIC

namespace pinarrayd {

int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

int64_t real_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void sleep_until_mono(int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t_ns % 1000000000LL);
  // EINTR: a signal woke us early; the deadline is absolute, so just sleep again.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) != 0) {
  }
}

SendResult send_blocking(Bus& bus, const pa_frame& f, int64_t deadline_ns) {
  for (;;) {
    const SendResult r = bus.try_send(f);
    if (r != SendResult::WouldBlock) return r;
    if (!bus.wait_writable(deadline_ns)) {
      if (bus.state() == BusState::Down) return SendResult::Down;
      if (mono_ns() >= deadline_ns) return SendResult::WouldBlock;
    }
  }
}

}  // namespace pinarrayd
