// sd_notify wrappers; every call is a no-op when NOTIFY_SOCKET is unset.
#include "notify.hpp"

#include <systemd/sd-daemon.h>  // sd_notify, sd_watchdog_enabled

namespace pinarrayd {

Notifier::Notifier() {
  uint64_t usec = 0;
  if (sd_watchdog_enabled(0, &usec) > 0) interval_ns_ = static_cast<int64_t>(usec) * 1000;
}

void Notifier::ready(const std::string& status) {
  sd_notify(0, ("READY=1\nSTATUS=" + status).c_str());
}

void Notifier::status(const std::string& status) {
  sd_notify(0, ("STATUS=" + status).c_str());
}

void Notifier::stopping() {
  sd_notify(0, "STOPPING=1");
}

void Notifier::watchdog(uint64_t progress, int64_t now_ns) {
  if (interval_ns_ <= 0 || now_ns - last_ping_ns_ < interval_ns_ / 2) return;
  if (progress == last_progress_) return;  // no progress: no ping
  last_progress_ = progress;
  last_ping_ns_ = now_ns;
  sd_notify(0, "WATCHDOG=1");
}

}  // namespace pinarrayd
