// Decode, validation and encoding of big plans off the sending thread: the sending thread copies
// the message into a pooled job, this worker turns it into a ready PlanResult, and the sending
// thread takes it back; every hand-over is a boost::lockfree SPSC queue (no lock, no allocation).
#pragma once

#include <atomic>      // std::atomic
#include <cstddef>     // size_t
#include <cstdint>     // int64_t, uint8_t, uint64_t
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <string>      // std::string
#include <thread>      // std::thread
#include <vector>      // std::vector

#include <boost/lockfree/spsc_queue.hpp>  // boost::lockfree::spsc_queue

#include "layout.hpp"         // Layout
#include "plan_validate.hpp"  // PlanResult

namespace pinarrayd {

// One message on its way through the worker and back. The sending thread owns it between
// take-out and push, and between pop_ready and recycle; the worker owns it otherwise.
struct PrepJob {
  std::vector<uint8_t> bytes;  // the plan_t message (capacity kept between uses)
  uint64_t tag = 0;            // the caller's: what the result is checked against when it returns
  int64_t handler_ns = 0;      // when the message was handled (LCM dispatched it)
  int64_t kernel_rx_real_ns = 0;
  int64_t validated_ns = 0;  // the worker finished it
  PlanResult result;         // ok results only come back; rejects are reported by the worker
  Plan retired;              // the plan it replaced, freed by the worker, not the sending thread
};

class PlanPrep {
 public:
  // reject(reason) is called on the worker thread for every message that fails validation.
  // depth jobs are allocated here, each with a buffer of reserve_bytes.
  PlanPrep(const Layout& layout, std::function<void(const std::string&)> reject, size_t depth,
           size_t reserve_bytes);
  ~PlanPrep();
  PlanPrep(const PlanPrep&) = delete;
  PlanPrep& operator=(const PlanPrep&) = delete;

  // rt_priority > 0: the worker runs SCHED_FIFO at that priority (below the sending thread's, so
  // it never delays a frame, and above ordinary load, so big plans and stream parts stay prompt),
  // when permitted.
  void start(int rt_priority = 0);
  void stop();

  // Sending thread: hand over a copy of the message. False when every job is in use (the worker
  // is that far behind); nothing was taken then.
  bool push(const void* buf, size_t n, uint64_t tag, int64_t handler_ns, int64_t kernel_rx_real_ns);
  // Sending thread: the next validated plan, in the order pushed, or nullptr.
  PrepJob* pop_ready();
  // Sending thread: done with a job from pop_ready (its plan moved out; job->retired may hold the
  // plan it replaced, which the worker frees).
  void recycle(PrepJob* job);
  // Messages pushed and not yet popped or rejected: while any are, later plans must follow them
  // through the worker to keep their order.
  int in_flight() const { return in_flight_.load(std::memory_order_acquire); }
  // Readable while ready results wait (an eventfd; pop_ready drains it).
  int ready_fd() const { return ready_fd_; }

 private:
  void run();
  void notify_worker();

  using Queue = boost::lockfree::spsc_queue<PrepJob*>;
  Layout layout_;
  std::function<void(const std::string&)> reject_;
  std::vector<std::unique_ptr<PrepJob>> jobs_;
  Queue free_;   // worker -> sending thread: jobs to fill
  Queue in_;     // sending thread -> worker: messages to validate
  Queue ready_;  // worker -> sending thread: validated plans
  Queue done_;   // sending thread -> worker: jobs whose plans were taken (to clean)
  std::atomic<int> in_flight_{0};
  std::atomic<bool> running_{false};
  int work_fd_ = -1;   // eventfd: the worker has something in in_ or done_, or must stop
  int ready_fd_ = -1;  // eventfd: something in ready_
  std::thread thread_;
};

}  // namespace pinarrayd
