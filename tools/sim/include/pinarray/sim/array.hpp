// A simulated array: N modules split over several CAN buses, on one fixed-step simulated clock.
#pragma once

#include <cstdint>     // int64_t, uint64_t
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <string>      // std::string
#include <vector>      // std::vector

#include "pinarray/protocol.h"       // pa_frame, pa_msg
#include "pinarray/sim/can_bus.hpp"  // CanBus
#include "pinarray/sim/module.hpp"   // SimModule
#include "pinarray/sim/motor.hpp"    // MotorParams

namespace pinarray::sim {

constexpr int64_t kMs = 1000000;  // ns
constexpr int kPidPeriodMs = 16;  // PA_PID_PERIOD_MS

struct ArrayConfig {
  int rows = 4, cols = 4;  // N = rows x cols modules, raster n = y * cols + x
  int buses = 0;           // 0: as few as max_per_bus allows
  int max_per_bus = 110;   // CAN transceivers: about 110 nodes per bus
  int64_t bitrate = 1000000;
  MotorParams motor;
  double dt_s = 1e-3;                         // actuator sub-step; divides the 16 ms control period
  bool dynamics = true;                       // false: only the receive side (no PID, no actuator)
  uint64_t seed = 1;                          // power-up positions and control-loop phases
  double x0_min_mm = 10.0, x0_max_mm = 60.0;  // power-up positions, uniform
};

// Raster module n <-> (bus, node): bus = n / per_bus, node = n % per_bus + 1.
struct Placement {
  int bus;
  uint8_t node;
};

class SimArray {
 public:
  explicit SimArray(const ArrayConfig& cfg);
  ~SimArray();
  SimArray(const SimArray&) = delete;
  SimArray& operator=(const SimArray&) = delete;

  int size() const { return static_cast<int>(mods_.size()); }
  int buses() const { return static_cast<int>(buses_.size()); }
  int per_bus() const { return per_bus_; }
  Placement placement(int n) const;
  int module_at(int bus, int node) const;  // -1 when no such module
  const ArrayConfig& config() const { return cfg_; }
  int64_t now_ns() const { return now_; }

  // The host side (one daemon per bus): a frame enters bus `bus`'s transmit queue at t (>= the
  // last time given for that bus); bus -1 queues it on every bus at the same time.
  void send(int bus, const pa_frame& f, int64_t t_ns);
  // Encode (exactly: a clamped field is an error, std::invalid_argument) and send.
  void send(int bus, const pa_msg& m, int64_t t_ns);
  // Run the clock to t (a multiple of dt when dynamics are on).
  void run_until(int64_t t_ns);
  // Enable and home every module (as pinarrayd does at start), then wait until all are homed
  // and settled at the level. Throws std::runtime_error naming the modules that did not home.
  void boot(double settle_s = 1.0);

  SimModule& module(int n) { return *mods_[static_cast<size_t>(n)]; }
  const SimModule& module(int n) const { return *mods_[static_cast<size_t>(n)]; }
  const CanBus& bus(int b) const { return buses_[static_cast<size_t>(b)]; }

  // Called after each sub-step with the time at its end (dynamics on).
  std::function<void(int64_t t_ns)> on_step;
  // Called when module n's computed input (pa_core_target) changes, at the frame's end time.
  // Only for modules listed in watch (empty: none).
  std::function<void(int n, int64_t t_ns, uint16_t target_hu)> on_target;
  std::vector<int> watch;
  // Every module -> host frame (feedback, heartbeat, ident), at its end time.
  std::function<void(int bus, const pa_frame& f, int64_t t_ns)> on_host_rx;
  // Attached to a real bus (SocketCAN): module frames go here instead of the simulated wire,
  // and inject() hands received frames to the modules of a bus.
  std::function<void(int bus, const pa_frame& f)> on_module_tx;
  void inject(int bus, const pa_frame& f);
  // Drop host frames not yet on the wire (a new plan replaces the rest of the current one).
  void cancel_pending();

  int64_t frames_delivered() const { return delivered_; }

 private:
  void deliver(int b, const pa_frame& f, int64_t t, int sender);
  ArrayConfig cfg_;
  int per_bus_ = 0;
  std::vector<CanBus> buses_;
  std::vector<std::unique_ptr<SimModule>> mods_;
  std::vector<int> bus_first_;  // first raster module of each bus
  std::vector<uint8_t> watched_;
  std::vector<int> phase_steps_;
  int steps_per_tick_ = 16;
  int64_t dt_ns_ = kMs;
  int64_t step_ = 0;
  int64_t now_ = 0;
  int64_t delivered_ = 0;
  std::vector<pa_frame> txbuf_;
};

// Rows x cols for N modules in one raster line set (cols <= 256, rows <= 256); throws if none.
void shape_for(int n, int& rows, int& cols);

}  // namespace pinarray::sim
