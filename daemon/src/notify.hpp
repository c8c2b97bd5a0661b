// systemd notification (sd_notify): READY, STATUS, STOPPING and the progress-gated watchdog.
#pragma once

#include <cstdint>  // uint64_t
#include <string>   // std::string

namespace pinarrayd {

class Notifier {
 public:
  Notifier();
  void ready(const std::string& status);
  void status(const std::string& status);
  void stopping();
  // Call often; pings WATCHDOG=1 at half the interval, but only if progress moved since the
  // last ping: a stalled sending thread lets systemd's watchdog fire.
  void watchdog(uint64_t progress, int64_t now_ns);
  bool watchdog_enabled() const { return interval_ns_ > 0; }
  int64_t watchdog_interval_ns() const { return interval_ns_; }

 private:
  int64_t interval_ns_ = 0;
  int64_t last_ping_ns_ = 0;
  uint64_t last_progress_ = 0;
};

}  // namespace pinarrayd
