// The plan worker: validated plans prepared off the sending thread, handed over lock-free.
#include "plan_prep.hpp"

#include <poll.h>         // poll, pollfd, POLLIN
#include <pthread.h>      // pthread_setschedparam
#include <sched.h>        // SCHED_FIFO, sched_param
#include <sys/eventfd.h>  // eventfd, EFD_NONBLOCK, EFD_CLOEXEC
#include <unistd.h>       // read, write, close

#include <cerrno>        // errno, EINTR
#include <system_error>  // std::system_error
#include <utility>       // std::move

namespace pinarrayd {

PlanPrep::PlanPrep(const Layout& layout, std::function<void(const std::string&)> reject,
                   size_t depth, size_t reserve_bytes)
    : layout_(layout),
      reject_(std::move(reject)),
      free_(depth),
      in_(depth),
      ready_(depth),
      done_(depth) {
  work_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  ready_fd_ = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
  if (work_fd_ < 0 || ready_fd_ < 0)
    throw std::system_error(errno, std::generic_category(), "plan worker eventfd");
  for (size_t i = 0; i < depth; ++i) {
    jobs_.push_back(std::make_unique<PrepJob>());
    jobs_.back()->bytes.reserve(reserve_bytes);
    free_.push(jobs_.back().get());
  }
}

PlanPrep::~PlanPrep() {
  stop();
  close(work_fd_);
  close(ready_fd_);
}

void PlanPrep::start(int rt_priority) {
  if (running_.exchange(true)) return;
  thread_ = std::thread([this, rt_priority] {
    if (rt_priority > 0) {
      sched_param sp{};
      sp.sched_priority = rt_priority;
      (void)pthread_setschedparam(pthread_self(), SCHED_FIFO, &sp);  // else SCHED_OTHER
    }
    run();
  });
}

void PlanPrep::stop() {
  if (!running_.exchange(false)) return;
  notify_worker();
  thread_.join();
}

void PlanPrep::notify_worker() {
  const uint64_t one = 1;
  (void)!write(work_fd_, &one, sizeof(one));  // EAGAIN only when saturated: a wake is pending
}

bool PlanPrep::push(const void* buf, size_t n, uint64_t tag, int64_t handler_ns,
                    int64_t kernel_rx_real_ns) {
  PrepJob* j = nullptr;
  if (!free_.pop(j)) return false;
  const uint8_t* b = static_cast<const uint8_t*>(buf);
  j->bytes.assign(b, b + n);  // no allocation: reserved for the longest plan the wire check takes
  j->tag = tag;
  j->handler_ns = handler_ns;
  j->kernel_rx_real_ns = kernel_rx_real_ns;
  j->validated_ns = 0;
  in_flight_.fetch_add(1, std::memory_order_acq_rel);
  in_.push(j);  // cannot fail: depth jobs in all, each in one queue at a time
  notify_worker();
  return true;
}

PrepJob* PlanPrep::pop_ready() {
  uint64_t v = 0;
  (void)!read(ready_fd_, &v, sizeof(v));  // drained before popping: a later push wakes again
  PrepJob* j = nullptr;
  if (!ready_.pop(j)) return nullptr;
  in_flight_.fetch_sub(1, std::memory_order_acq_rel);
  return j;
}

void PlanPrep::recycle(PrepJob* job) {
  done_.push(job);
  notify_worker();
}

void PlanPrep::run() {
  while (running_.load()) {
    PrepJob* j = nullptr;
    // Clean returned jobs first (free the plans they replaced), so the pool refills.
    while (done_.pop(j)) {
      j->retired = Plan{};
      j->result = PlanResult{};
      free_.push(j);
    }
    if (in_.pop(j)) {
      j->result = plan_from_bytes(j->bytes.data(), j->bytes.size(), layout_);
      j->validated_ns = mono_ns();
      if (j->result.ok) {
        ready_.push(j);
        const uint64_t one = 1;
        (void)!write(ready_fd_, &one, sizeof(one));
      } else {
        reject_(j->result.reason);
        j->result = PlanResult{};
        free_.push(j);
        in_flight_.fetch_sub(1, std::memory_order_acq_rel);
      }
      continue;
    }
    pollfd p{work_fd_, POLLIN, 0};
    if (poll(&p, 1, 100) > 0) {
      uint64_t v = 0;
      (void)!read(work_fd_, &v, sizeof(v));
    }
  }
}

}  // namespace pinarrayd
