// ManualClock: each waiter blocks in poll on its own eventfd and the caller's descriptors; the
// clock writes that eventfd when time reaches the waiter's deadline.
#include "manual_clock.hpp"

#include <gtest/gtest.h>  // ADD_FAILURE
#include <poll.h>         // poll, pollfd
#include <sys/eventfd.h>  // eventfd
#include <unistd.h>       // read, write, close

#include <algorithm>  // std::find, std::min
#include <chrono>     // std::chrono
#include <cstdlib>    // std::abort
#include <stdexcept>  // std::runtime_error
#include <thread>     // std::this_thread::sleep_for

namespace testing_pa {

struct ManualClock::Slot {
  int efd = -1;             // written when the deadline is reached
  bool blocked = false;     // inside wait()
  bool signaled = false;    // efd written, not yet read by the waiter
  int64_t deadline = 0;     // while blocked
  std::vector<pollfd> fds;  // while blocked: the caller's descriptors
};

class ManualClock::ManualWaiter : public pinarrayd::Waiter {
 public:
  explicit ManualWaiter(ManualClock& c) : c_(c) {
    s_.efd = eventfd(0, EFD_NONBLOCK | EFD_CLOEXEC);
    if (s_.efd < 0) throw std::runtime_error("ManualClock: eventfd");
    std::lock_guard<std::mutex> lk(c_.mu_);
    c_.slots_.push_back(&s_);
  }
  ~ManualWaiter() override {
    {
      std::lock_guard<std::mutex> lk(c_.mu_);
      c_.slots_.erase(std::find(c_.slots_.begin(), c_.slots_.end(), &s_));
    }
    c_.cv_.notify_all();
    close(s_.efd);
  }
  ManualWaiter(const ManualWaiter&) = delete;
  ManualWaiter& operator=(const ManualWaiter&) = delete;

  bool wait(int64_t deadline_ns, pollfd* fds, nfds_t n) override {
    for (nfds_t i = 0; i < n; ++i) fds[i].revents = 0;
    {
      std::lock_guard<std::mutex> lk(c_.mu_);
      if (c_.now_ >= deadline_ns) return true;
      s_.blocked = true;
      s_.deadline = deadline_ns;
      s_.fds.assign(fds, fds + n);
    }
    c_.cv_.notify_all();
    std::vector<pollfd> p(n + 1);
    p[0] = {s_.efd, POLLIN, 0};
    for (nfds_t i = 0; i < n; ++i) p[i + 1] = fds[i];
    while (poll(p.data(), n + 1, -1) < 0) {
    }
    uint64_t v = 0;
    if (p[0].revents & POLLIN) (void)!read(s_.efd, &v, sizeof(v));
    for (nfds_t i = 0; i < n; ++i) fds[i].revents = p[i + 1].revents;
    bool due = false;
    {
      std::lock_guard<std::mutex> lk(c_.mu_);
      s_.blocked = false;
      s_.signaled = false;
      s_.fds.clear();
      due = c_.now_ >= deadline_ns;
    }
    c_.cv_.notify_all();
    return due;
  }

 private:
  ManualClock& c_;
  Slot s_;
};

ManualClock::ManualClock(int64_t start_ns, int64_t real_offset_ns)
    : now_(start_ns), real_offset_(real_offset_ns) {}

ManualClock::~ManualClock() {
  std::lock_guard<std::mutex> lk(mu_);
  if (!slots_.empty()) std::abort();  // a waiter outlives its clock: a bug in the test
}

int64_t ManualClock::mono_ns() const {
  std::lock_guard<std::mutex> lk(mu_);
  return now_;
}

int64_t ManualClock::real_ns() const {
  std::lock_guard<std::mutex> lk(mu_);
  return now_ + real_offset_;
}

std::unique_ptr<pinarrayd::Waiter> ManualClock::make_waiter() {
  return std::make_unique<ManualWaiter>(*this);
}

bool ManualClock::settled_locked() {
  for (Slot* s : slots_) {
    if (!s->blocked || s->signaled || s->deadline <= now_) return false;
    // A readable descriptor wakes the waiter by itself: not settled yet.
    std::vector<pollfd> p = s->fds;
    if (!p.empty() && poll(p.data(), p.size(), 0) > 0) return false;
  }
  return true;
}

void ManualClock::settle() {
  std::unique_lock<std::mutex> lk(mu_);
  // A hang guard, not a timing bound: a thread that never blocks again is a bug in the code
  // under test (or a waiter that was not destroyed), reported instead of hanging ctest.
  const auto give_up = std::chrono::steady_clock::now() + std::chrono::seconds(20);
  while (!settled_locked()) {
    if (std::chrono::steady_clock::now() > give_up) {
      ADD_FAILURE() << "ManualClock: a waiting thread did not block again within 20 s";
      throw std::runtime_error("ManualClock::settle gave up");
    }
    cv_.wait_for(lk, std::chrono::milliseconds(1));
  }
}

void ManualClock::set_now_locked(int64_t t) {
  if (t > now_) now_ = t;
  for (Slot* s : slots_) {
    if (s->blocked && !s->signaled && s->deadline <= now_) {
      const uint64_t one = 1;
      (void)!write(s->efd, &one, sizeof(one));
      s->signaled = true;
    }
  }
}

int64_t ManualClock::step() {
  settle();
  std::lock_guard<std::mutex> lk(mu_);
  int64_t next = -1;
  for (Slot* s : slots_) {
    if (s->blocked && (next < 0 || s->deadline < next)) next = s->deadline;
  }
  if (next >= 0) set_now_locked(next);
  return next;
}

void ManualClock::run_until(int64_t t) {
  for (;;) {
    settle();
    std::unique_lock<std::mutex> lk(mu_);
    int64_t next = -1;
    for (Slot* s : slots_) {
      if (s->blocked && (next < 0 || s->deadline < next)) next = s->deadline;
    }
    if (next < 0 || next > t) {
      set_now_locked(t);
      break;
    }
    set_now_locked(next);
  }
  settle();
}

void ManualClock::jump_to(int64_t t) {
  {
    std::lock_guard<std::mutex> lk(mu_);
    set_now_locked(t);
  }
}

bool wait_sim_wire_done(const pinarrayd::SimBus& bus) {
  for (int i = 0; i < 20000; ++i) {
    if (bus.stats().host_frames == bus.counters().tx_frames) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  return false;
}

}  // namespace testing_pa
