// The daemon: bus + scheduler + LCM (plans and commands in; status, feedback, array state out).
#pragma once

#include <atomic>      // std::atomic
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <mutex>       // std::mutex
#include <string>      // std::string
#include <thread>      // std::thread
#include <vector>      // std::vector

#include <boost/lockfree/spsc_queue.hpp>  // boost::lockfree::spsc_queue
#include <lcm/lcm-cpp.hpp>                // lcm::LCM, lcm::ReceiveBuffer

#include "bus.hpp"                 // Bus
#include "clock.hpp"               // Clock, Waiter, system_clock
#include "config.hpp"              // Config
#include "notify.hpp"              // Notifier
#include "plan_prep.hpp"           // PlanPrep, PrepJob
#include "plan_validate.hpp"       // PlanResult
#include "pinarray/module_core.h"  // pa_core (the prediction's shadow modules)
#include "scheduler.hpp"           // Scheduler
#include "sim_bus.hpp"             // SimBus

namespace pinarrayd {

struct DaemonCounters {
  int64_t plans_received = 0;
  int64_t plans_rejected = 0;  // plans and commands that failed validation
  int64_t commands_received = 0;
  int64_t feedback_published = 0;
  int64_t stats_published = 0;       // module_stats_t from STATS frames
  int64_t heartbeat_mismatches = 0;  // module built with another layout version/hash
  int64_t plans_duplicate = 0;  // the same shared-start plan again (multicast repeats): ignored
  int64_t last_plan_id = 0;     // newest plan whose first frame went out, and when (us)
  int64_t last_plan_first_frame_utime = 0;
  int64_t stream_parts = 0;       // parts appended to a streamed plan (first_item > 0)
  int64_t streams_timed_out = 0;  // streams closed after stream_timeout without their last part
  int64_t stream_repeats = 0;     // stream parts that came again (ignored, receipt re-sent)
  int64_t stream_parts_held = 0;  // parts that came ahead of a missing one (held until it came)
  int64_t stream_acks = 0;        // stream_ack_t published
  int64_t stream_acks_dropped = 0;
  int64_t plans_offloaded = 0;   // validated on the plan worker (above plan_inline_bytes)
  int64_t plans_superseded = 0;  // validated on the worker after a newer cancel or e-stop: dropped
  std::string last_reject_reason;
};

// Where one plan's time went, for the latency benchmark: CLOCK_MONOTONIC ns, except the kernel's
// receive stamp, which LCM takes from SO_TIMESTAMP in CLOCK_REALTIME.
struct PlanTrace {
  int64_t plan_id = 0;
  int64_t kernel_rx_real_ns = 0;  // the datagram reached the daemon's socket
  int64_t handler_ns = 0;         // the plan handler began (LCM dispatched it)
  int64_t validated_ns = 0;       // decoded, validated, every frame encoded exactly
  int64_t submitted_ns = 0;       // handed to the scheduler (after the prediction update)
  int64_t sent_ns = 0;            // its first frame handed to the bus
};
using PlanTraceHook = std::function<void(const PlanTrace&)>;

class Daemon {
 public:
  // Its timing (the scheduler's slots, stream timeouts, status periods, start_utime) runs on
  // clock: the system clock, or a manual one in tests.
  explicit Daemon(Config cfg, Clock& clock = system_clock());
  ~Daemon();
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Open the bus and LCM, start the threads. Returns an error message, empty on success.
  std::string start();
  // Handle LCM and publish status until stop becomes true; then stop (hold if configured).
  void run(const std::atomic<bool>& stop, const std::atomic<int>* stall_request = nullptr);
  void shutdown();

  Scheduler& scheduler() { return *sched_; }
  Bus& bus() { return *bus_; }
  SimBus* sim() { return sim_; }
  lcm::LCM& lcm() { return *lcm_; }
  DaemonCounters counters() const;
  const Config& config() const { return cfg_; }
  // Hook for benchmarks: called on the sending thread after the hand-off (plan frames too).
  void set_extra_sent_hook(SentHook h) { extra_hook_ = std::move(h); }
  // Before start(): false moves LCM handling back to the status thread (run()), which hands each
  // plan to the sending thread; for the latency benchmark's side-by-side comparison.
  void set_lcm_on_sender(bool on) { lcm_on_sender_ = on; }
  // Before start(): false leaves the PM QoS CPU latency alone (benchmarks: with and without).
  void set_cpu_latency_qos(bool on) { cpu_latency_qos_ = on; }
  // Hook for benchmarks: called on the sending thread when a plan's first frame went out.
  void set_plan_trace_hook(PlanTraceHook h) { trace_hook_ = std::move(h); }

  // Validation + scheduling of raw LCM bytes, on the calling thread (as the subscriptions do for
  // small plans; for tests, fuzzing, benchmarks). Not while LCM messages are being handled.
  void handle_plan_bytes(const void* buf, size_t n);
  void handle_command_bytes(const void* buf, size_t n);

 private:
  // may_offload (LCM's handler on the sending thread): a big plan goes to the plan worker.
  void handle_plan(const void* buf, size_t n, PlanTrace* trace, bool may_offload);
  // A validated plan or part (inline, or back from the worker): streams, repeats, submission.
  // replaced receives the plan it replaces (to be freed off this thread), when given.
  void accept_plan(PlanResult& r, PlanTrace* trace, Plan* replaced);
  // Sending thread: take the worker's validated plans, in order.
  void take_prepared();
  // A part with first_item > 0: appended to the open stream, or rejected (nothing changes).
  void handle_part(PlanResult& r);
  // Close a stream whose next part is overdue (status thread).
  void check_stream_timeout();
  // Append an in-order part to the stream (stream_mu_ held); false (rejected) when the plan is
  // no longer being sent.
  // kind names it in a reject reason ("part", "held part").
  bool append_part(PlanResult& r, const char* kind);
  // Streams recently closed or replaced: a part of one that comes again is a repeat.
  void remember_closed(int64_t plan_id);
  bool is_closed(int64_t plan_id) const;
  // A receipt for the planner (stream_ack_t): queued by the LCM-handling thread or the status
  // thread, published by the status thread (no LCM publish on the sending thread).
  void queue_ack(int64_t plan_id, int32_t items, bool gap, bool closed);
  void publish_acks();
  void on_plan(const lcm::ReceiveBuffer* rb, const std::string& chan);
  void on_command(const lcm::ReceiveBuffer* rb, const std::string& chan);
  void reject(const std::string& reason);
  void rx_loop();
  void on_sent(const pa_frame& f, int64_t plan_id, int64_t t_ns);
  void publish_status();
  void publish_array();
  std::string status_line() const;

  Config cfg_;
  Clock& clock_;
  // run()'s waits: made in start() (before the thread that calls run() can wait in it, so a
  // manual clock counts it from then) and released when run() returns.
  std::unique_ptr<Waiter> status_waiter_;
  std::unique_ptr<Bus> bus_;
  SimBus* sim_ = nullptr;
  std::unique_ptr<Scheduler> sched_;
  std::unique_ptr<lcm::LCM> lcm_;
  // Plans above cfg_.plan_inline_bytes, and any plan while earlier ones are still there, are
  // validated on this worker (LCM on the sending thread only). Commands bump cmd_epoch_: a plan
  // the worker returns after a newer cancel or e-stop is dropped, as if it had come before it.
  std::unique_ptr<PlanPrep> prep_;
  uint64_t cmd_epoch_ = 0;  // the LCM-handling thread only
  Notifier notifier_;
  SentHook extra_hook_;
  PlanTraceHook trace_hook_;
  mutable std::mutex mu_;
  DaemonCounters counters_;
  PlanTrace trace_;       // the newest submitted plan's stamps, until its first frame goes out
  bool predict_ = false;  // array_state_t is published: keep shadow_ and predicted_
  std::vector<pa_core> shadow_;     // every frame handed to the bus, applied in order
  std::vector<pa_core> predicted_;  // the final shape: shadow when the newest plan came + that
                                    // plan + the commands sent since
  // The newest plan's prediction is worked out by the status thread (publish_array), not on the
  // path from receive to first frame: the handler only copies its inputs (no allocation: the
  // buffers are reserved at start).
  void update_prediction();
  bool pred_pending_ = false;
  uint64_t pred_gen_ = 0;
  std::vector<pa_core> pred_base_;     // shadow_ when the plan arrived
  std::vector<pa_frame> pred_frames_;  // the plan's frames
  std::vector<pa_frame> pred_cmds_;    // commands handed to the bus since, in order
  bool pred_stream_open_ = false;      // pred_frames_ is an open stream: more parts will come
  std::atomic<bool> rx_running_{false};
  std::thread rx_thread_;
  bool started_ = false;
  bool lcm_on_sender_ = true;
  bool cpu_latency_qos_ = true;
  int64_t last_reject_log_ns_ = 0;
  // The streamed plan being received (plan_t.more): what its parts must continue. stream_mu_
  // orders the handler's appends and the status thread's timeout close; taken before mu_.
  struct Stream {
    bool open = false;
    int64_t plan_id = 0;
    int32_t items = 0;  // items received so far: the next part's first_item
    int32_t slots = 0;  // time slots so far (frames, CLEAR, items skipped for other buses)
    int8_t display = 0;
    int16_t rows = 0, cols = 0;
    int8_t addressing = 0;
    double t_msg_s = 0;
    int64_t last_part_ns = 0;  // CLOCK_MONOTONIC of the newest part
  };
  std::mutex stream_mu_;
  Stream stream_;
  // Parts of the open stream that came ahead of a missing one, until it comes (stream_mu_).
  static constexpr size_t kMaxHeldParts = 8;
  std::vector<PlanResult> held_;
  struct ClosedStream {
    int64_t plan_id = 0;
    int64_t t_ns = 0;  // when it was closed
  };
  static constexpr size_t kClosedStreams = 8;
  ClosedStream closed_[kClosedStreams];
  size_t closed_next_ = 0;
  struct StreamAck {
    int64_t plan_id = 0;
    int32_t items = 0, held = 0;
    bool gap = false, closed = false;
  };
  // Receipts to publish, one producer at a time (the LCM-handling thread, or the status thread
  // under stream_mu_); the status thread publishes them when ack_fd_ is readable.
  boost::lockfree::spsc_queue<StreamAck> acks_{256};
  int ack_fd_ = -1;
  // The newest accepted plan with a shared start: (plan_id, start_utime). Senders repeat such a
  // plan to reach every daemon over lossy multicast; a repeat must not restart it.
  int64_t shared_plan_id_ = 0, shared_plan_start_ = 0;
  // The last STATS published per node (receive thread only).
  struct StatsSeen {
    bool any = false;
    int64_t t_ns = 0;
    int32_t v[5] = {0, 0, 0, 0, 0};  // TEC, REC, EFLG, RX_OVERFLOWS, REJECTS
  };
  StatsSeen stats_seen_[128];
  int suppressed_rejects_ = 0;
};

}  // namespace pinarrayd
