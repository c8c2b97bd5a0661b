// Discrete-event CAN wire: arbitration and stuffed frame timing (can_timing from the daemon).
#include "pinarray/sim/can_bus.hpp"

#include <algorithm>  // std::max, std::min
#include <limits>     // std::numeric_limits
#include <stdexcept>  // std::invalid_argument

#include "can_timing.hpp"  // pinarrayd::can_frame_ns (daemon/src, the daemon's own bit model)

namespace pinarray::sim {

void CanBus::host_send(const pa_frame& f, int64_t t_ready_ns) {
  if (!host_.empty() && t_ready_ns < host_.back().t_ready) {
    throw std::invalid_argument("CanBus::host_send: frames must be queued in time order");
  }
  host_.push_back({f, t_ready_ns, kHost});
}

void CanBus::module_send(int sender, const pa_frame& f, int64_t t_ready_ns) {
  mod_.push_back({f, t_ready_ns, sender});
}

void CanBus::advance(int64_t t_ns, const Deliver& deliver) {
  for (;;) {
    if (busy_) {
      if (cur_end_ > t_ns) return;  // still on the wire
      busy_ = false;
      const Pending done = cur_;
      deliver(done.f, cur_end_, done.sender);
      continue;
    }
    // The wire is idle from free_at_: the earliest time any frame is ready.
    int64_t t_first = std::numeric_limits<int64_t>::max();
    if (!host_.empty()) t_first = host_.front().t_ready;
    for (const Pending& p : mod_) t_first = std::min(t_first, p.t_ready);
    if (t_first == std::numeric_limits<int64_t>::max()) return;
    const int64_t t_start = std::max(free_at_, t_first);
    if (t_start > t_ns) return;
    // Arbitration among everything ready at t_start: the lowest identifier wins.
    int best = -2;  // -1: host head, >= 0: index into mod_
    uint16_t best_id = 0xFFFF;
    if (!host_.empty() && host_.front().t_ready <= t_start) {
      best = -1;
      best_id = host_.front().f.id;
    }
    int ready = best == -1 ? 1 : 0;
    for (size_t i = 0; i < mod_.size(); ++i) {
      if (mod_[i].t_ready > t_start) continue;
      ++ready;
      if (mod_[i].f.id < best_id) {
        best_id = mod_[i].f.id;
        best = static_cast<int>(i);
      }
    }
    stats_.arbitration_waits += ready - 1;
    if (best == -1) {
      cur_ = host_.front();
      host_.pop_front();
      stats_.max_host_wait_ns = std::max(stats_.max_host_wait_ns, t_start - cur_.t_ready);
      ++stats_.host_frames;
    } else {
      cur_ = mod_[static_cast<size_t>(best)];
      mod_.erase(mod_.begin() + best);
      ++stats_.module_frames;
    }
    const int64_t dur = pinarrayd::can_frame_ns(cur_.f, bitrate_);
    stats_.bits += (dur * bitrate_ + 500000000) / 1000000000;
    stats_.busy_ns += dur;
    busy_ = true;
    cur_end_ = t_start + dur;
    free_at_ = cur_end_;
  }
}

}  // namespace pinarray::sim
