// One pinarrayd per bus, all driven by one plan: an array split over several CAN buses.
#pragma once

#include <lcm/lcm-cpp.hpp>  // lcm::LCM, lcm::ReceiveBuffer

#include <cstdint>  // int64_t
#include <map>      // std::map
#include <memory>   // std::unique_ptr
#include <mutex>    // std::mutex
#include <string>   // std::string
#include <utility>  // std::pair
#include <vector>   // std::vector

#include "pinarray/daemon_process.hpp"           // pinarray::DaemonProcess
#include "pinarray/experiments/netns_hosts.hpp"  // NetnsHosts
#include "pinarray/feedback_t.hpp"               // pinarray::feedback_t
#include "pinarray/plan_t.hpp"                   // pinarray::plan_t
#include "pinarray/status_t.hpp"                 // pinarray::status_t

namespace pinarray::experiments {

struct FleetOptions {
  int rows = 1, cols = 1;  // the whole array
  int n = 1;               // modules 1..n of it (raster order) are populated
  int max_per_bus = 110;   // a new bus (and daemon) every max_per_bus modules
  int64_t bitrate = 1000000;
  double t_msg_s = 0.005;
  // SCHED_FIFO in every daemon when permitted (as a deployed daemon runs): without it, on a
  // loaded host, a daemon's LATCH can leave tens of ms late.
  bool realtime = true;
  std::string pinarrayd;           // empty: default_pinarrayd()
  std::string channel = "FLEET_";  // prefix: <channel>PLAN shared, <channel>B<k>_ per daemon
  // 0: every daemon on this host's loopback (LCM ttl=0). H > 0: H network namespaces made by
  // the fleet stand in for H Pis joined by a switch (NetnsHosts; needs root): the buses are
  // shared out over them in order, this thread runs in a planner namespace, LCM has ttl=1.
  int hosts = 0;
  double start_timeout_s = 30;
};

// A module's FEEDBACK samples: receive time (CLOCK_REALTIME us) and position (strokes).
struct FeedbackSample {
  int64_t t_us;
  double position;
  double target;
};

class Fleet {
 public:
  // Starts ceil(n / max_per_bus) daemons on one private LCM URL (ttl=0), each `--bus sim` with
  // its window of modules (--first-module, --module-count) and the shared plan channel; waits
  // until each reports status with nothing queued (its CFG_GEOMETRY frames sent).
  // Throws std::runtime_error when one does not come up.
  explicit Fleet(const FleetOptions& o);
  ~Fleet();
  Fleet(const Fleet&) = delete;
  Fleet& operator=(const Fleet&) = delete;

  int buses() const { return static_cast<int>(daemons_.size()); }
  // The host (0-based; 0 without hosts) bus b's daemon runs on.
  int host_of(int bus) const;
  // Bus (0-based) and node of module m (0-based raster index).
  std::pair<int, int> place(int m) const;
  // FEEDBACK from module m every period_s (a multiple of 10 ms), through its bus's daemon.
  void request_feedback(int m, double period_s);
  void publish(const pinarray::plan_t& p);
  // Multicast may drop a big plan at a busy receiver: publish, then repeat it until every
  // daemon's status names it (a daemon ignores a repeat of its shared-start plan), at most
  // until 0.2 s before p.start_utime. The number of repeats; throws if a daemon never got it.
  int publish_until_all_have(const pinarray::plan_t& p);
  void pump(double seconds);
  // Pump until each module's newest FEEDBACK sample is stamped at or after t_us, at most
  // timeout_s more. A daemon starved of CPU publishes FEEDBACK late (it queues it); each
  // sample carries its receive time, so waiting for the record to be complete loses nothing.
  // False when some module's record still ends before t_us.
  bool pump_until_samples(const std::vector<int>& modules, int64_t t_us, double timeout_s);
  std::vector<FeedbackSample> samples(int m) const;
  void clear_samples();
  std::vector<pinarray::status_t> statuses() const;
  // Wall clock now, microseconds since the epoch (the clock of plan_t.start_utime).
  static int64_t now_us();
  // SIGTERM every daemon; the number that did not exit with 0.
  int stop();

 private:
  void on_status(const lcm::ReceiveBuffer*, const std::string& ch, const pinarray::status_t* s);
  void on_feedback(const lcm::ReceiveBuffer*, const std::string& ch, const pinarray::feedback_t* f);
  std::string prefix(int bus) const;

  FleetOptions o_;
  std::string url_;
  // Destroyed last: after LCM and the daemons have stopped (the namespaces go with it).
  std::unique_ptr<NetnsHosts> hosts_;
  // This thread SCHED_FIFO while the fleet lives (the measuring side; see the constructor);
  // its scheduling goes back when the fleet is destroyed, also when the constructor throws.
  // Declared before lcm_: LCM's receive thread has ended by then.
  struct FifoScope {
    int policy = -1;  // the thread's scheduling before, or -1: unchanged
    int priority = 0;
    void enter(int fifo_priority);
    ~FifoScope();
  } fifo_;
  std::unique_ptr<lcm::LCM> lcm_;
  std::vector<std::unique_ptr<DaemonProcess>> daemons_;
  mutable std::mutex mu_;
  std::map<std::string, int> bus_of_prefix_;
  std::vector<pinarray::status_t> status_;
  std::vector<bool> have_status_;
  std::map<std::pair<int, int>, std::vector<FeedbackSample>> feedback_;  // (bus, node)
};

}  // namespace pinarray::experiments
