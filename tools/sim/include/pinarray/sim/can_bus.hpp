// A discrete-event classical CAN bus: arbitration by identifier, exact stuffed frame durations.
#pragma once

#include <cstdint>     // int64_t
#include <deque>       // std::deque
#include <functional>  // std::function
#include <vector>      // std::vector

#include "pinarray/protocol.h"  // pa_frame

namespace pinarray::sim {

struct CanBusStats {
  int64_t host_frames = 0;
  int64_t module_frames = 0;
  int64_t bits = 0;               // stuffed bits of every completed frame
  int64_t busy_ns = 0;            // time the wire carried a frame
  int64_t arbitration_waits = 0;  // frames that found the bus busy or lost arbitration
  int64_t max_host_wait_ns = 0;   // longest time a host frame waited for the wire
};

// Who sent a completed frame.
constexpr int kHost = -1;

// Frames become ready at a time; when the wire is idle the lowest identifier among the ready
// frames wins (the host's transmit queue is FIFO, like a SocketCAN netdev: only its head
// competes; every module frame competes, as the MCP2515's TX buffers do). The wire is busy for
// the frame's stuffed length at the bit rate (the daemon's can_timing, the same code).
class CanBus {
 public:
  using Deliver = std::function<void(const pa_frame& f, int64_t t_end_ns, int sender)>;
  explicit CanBus(int64_t bitrate = 1000000) : bitrate_(bitrate) {}
  // Host frames must be handed over in nondecreasing t_ready (throws std::invalid_argument).
  void host_send(const pa_frame& f, int64_t t_ready_ns);
  void module_send(int sender, const pa_frame& f, int64_t t_ready_ns);
  // Run the wire up to t_ns, calling deliver for every frame that completed by then.
  void advance(int64_t t_ns, const Deliver& deliver);
  void drop_host_queue() { host_.clear(); }
  size_t host_queue() const { return host_.size(); }
  bool idle() const { return host_.empty() && mod_.empty() && !busy_; }
  int64_t bitrate() const { return bitrate_; }
  const CanBusStats& stats() const { return stats_; }

 private:
  struct Pending {
    pa_frame f;
    int64_t t_ready;
    int sender;
  };
  int64_t bitrate_;
  std::deque<Pending> host_;
  std::vector<Pending> mod_;
  bool busy_ = false;
  Pending cur_{};
  int64_t cur_end_ = 0;
  int64_t free_at_ = 0;  // the wire is idle from here
  CanBusStats stats_;
};

}  // namespace pinarray::sim
