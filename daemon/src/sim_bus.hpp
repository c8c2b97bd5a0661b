// The embedded simulated bus: R x C modules (shared pa_core + first-order actuator) on a CAN
// bus that takes each frame's real stuffed duration and arbitrates by identifier.
#pragma once

#include <condition_variable>  // std::condition_variable
#include <cstdint>             // int64_t, uint8_t
#include <deque>               // std::deque
#include <mutex>               // std::mutex
#include <string>              // std::string
#include <thread>              // std::thread
#include <vector>              // std::vector

#include "bus.hpp"                 // Bus
#include "pinarray/module_core.h"  // pa_core

namespace pinarrayd {

struct SimModuleSpec {
  uint8_t node;  // 1..127
  uint8_t x, y;  // where it sits (for array_state_t raster order); it learns it by CFG_GEOMETRY
};

struct SimConfig {
  int rows = 4, cols = 4;
  std::vector<SimModuleSpec> modules;
  int64_t bitrate = 500000;
  int txqueuelen = 10;     // host transmit queue, like a CAN netdev's default txqueuelen
  double tau_s = 0.05;     // actuator time constant of the first-order model
  bool heartbeat = true;   // each module sends HEARTBEAT (then STATS) about once a second
  size_t rx_queue = 4096;  // module -> host frames waiting for receive()
  // The simulated controller stands in for hardware that never wakes late: SCHED_FIFO for its
  // thread when permitted (only with the daemon's realtime option).
  bool realtime = false;
  int rt_priority = 51;
};

struct SimModuleView {
  uint8_t node, x, y;
  double target;    // strokes: pa_core_target() / 65536
  double position;  // strokes: the actuator model
  uint8_t flags;
  uint32_t frames, rejects;
};

struct SimBusStats {
  int64_t host_frames = 0;    // host frames that completed on the simulated wire
  int64_t module_frames = 0;  // module frames that completed
  int64_t host_bits = 0;      // stuffed bits of those host frames
  int64_t busy_ns = 0;        // time the wire was busy
  int64_t arbitration_losses = 0;
  int64_t last_host_end_ns = 0;  // CLOCK_MONOTONIC end of the last host frame on the wire
};

class SimBus : public Bus {
 public:
  explicit SimBus(SimConfig cfg);
  ~SimBus() override;
  SimBus(const SimBus&) = delete;
  SimBus& operator=(const SimBus&) = delete;

  std::string name() const override { return "sim"; }
  SendResult try_send(const pa_frame& f) override;
  bool wait_writable(int64_t deadline_ns) override;
  bool receive(RxFrame* out, int timeout_ms) override;
  bool reopen() override { return true; }
  bool flush(int timeout_ms) override;
  BusState state() const override { return BusState::Ok; }
  BusCounters counters() const override;

  std::vector<SimModuleView> snapshot() const;
  SimBusStats stats() const;
  const SimConfig& config() const { return cfg_; }

 private:
  struct Pending {
    pa_frame f;
    int64_t t_ready;  // CLOCK_MONOTONIC ns from which it competes for the bus
  };
  struct Module {
    SimModuleSpec spec;
    pa_core core;
    double pos_hu;    // actuator position, hu
    int64_t t_pos;    // time of pos_hu
    uint16_t tgt_hu;  // target pos_hu moves toward
    std::deque<Pending> tx;
    int64_t next_heartbeat;
    int64_t next_feedback;  // 0: none scheduled
    uint8_t fb_seq;
    uint8_t stats_seq;
    int64_t t_start;
  };

  void run();
  void advance(Module& m, int64_t t) const;
  void deliver_host(const pa_frame& f, int64_t t);
  void queue_feedback(Module& m, int64_t t);
  void queue_ident(Module& m, int64_t t);
  void queue_heartbeat(Module& m, int64_t t);  // and STATS after it, as the firmware
  void queue_stats(Module& m, int64_t t);
  void fire_timers(int64_t t);
  int64_t next_timer() const;

  SimConfig cfg_;
  mutable std::mutex mu_;
  std::condition_variable work_cv_;   // bus thread: something to send
  std::condition_variable space_cv_;  // writers: queue has room
  std::condition_variable rx_cv_;     // readers: a module frame arrived
  std::deque<Pending> host_q_;
  std::deque<RxFrame> rx_q_;
  std::vector<Module> modules_;
  BusCounters counters_;
  SimBusStats stats_;
  int64_t bus_free_ = 0;
  int64_t real_offset_ = 0;  // CLOCK_REALTIME - CLOCK_MONOTONIC
  bool running_ = true;
  std::thread thread_;
};

}  // namespace pinarrayd
