// The fork-join pool behind fork_join(): workers sleep on a condition variable, spin a little
// after each run (a pursuit's recomputations come back to back), join a run only while it is
// open, and take tasks by an atomic counter.
#include "fork_join.hpp"

#include <algorithm>           // std::clamp, std::min
#include <atomic>              // std::atomic
#include <chrono>              // std::chrono::steady_clock
#include <condition_variable>  // std::condition_variable
#include <mutex>               // std::mutex, std::unique_lock
#include <thread>              // std::thread, std::this_thread::yield
#include <vector>              // std::vector

namespace pinarray::planners::detail {

namespace {

// Set on a thread while it runs a run's tasks (the caller in drain(), the workers always): a
// fork_join from inside a task runs its tasks itself (the run_mu_ it would try is its own run's).
thread_local bool t_in_run = false;

class Pool {
 public:
  static Pool& get() {
    static Pool p;
    return p;
  }
  int threads() const { return threads_.load(); }
  void set_threads(int n) { threads_.store(std::clamp(n, 1, 64)); }

  void run(int n, const std::function<void(int)>& task) {
    const int want = std::min(threads(), n);
    if (t_in_run) {
      for (int i = 0; i < n; ++i) task(i);
      return;
    }
    std::unique_lock<std::mutex> busy(run_mu_, std::try_to_lock);
    if (want <= 1 || !busy.owns_lock()) {
      for (int i = 0; i < n; ++i) task(i);
      return;
    }
    start_workers(want - 1);
    task_ = &task;
    n_ = n;
    next_.store(0, std::memory_order_relaxed);
    helpers_ = want - 1;
    state_.store(0, std::memory_order_release);  // open: helpers may join
    {
      std::lock_guard<std::mutex> g(mu_);
      generation_.fetch_add(1, std::memory_order_release);
    }
    cv_.notify_all();
    t_in_run = true;
    drain();
    t_in_run = false;
    // Out of tasks: close the run (a helper that has not joined yet never will; waiting for a
    // sleeping thread to wake would cost more than its share), then wait for those that joined
    // to finish their last task.
    state_.fetch_sub(kClosed, std::memory_order_acq_rel);
    while (state_.load(std::memory_order_acquire) != -kClosed) std::this_thread::yield();
  }

 private:
  static constexpr int kClosed = 1 << 20;
  Pool() {
    const unsigned hc = std::thread::hardware_concurrency();
    threads_.store(static_cast<int>(std::clamp(hc == 0 ? 1u : hc, 1u, 4u)));
  }
  ~Pool() {
    {
      std::lock_guard<std::mutex> g(mu_);
      stop_ = true;
      generation_.fetch_add(1);
    }
    cv_.notify_all();
    for (auto& t : workers_) t.join();
  }
  void drain() {
    for (int i; (i = next_.fetch_add(1, std::memory_order_relaxed)) < n_;) (*task_)(i);
  }
  void start_workers(int k) {
    while (static_cast<int>(workers_.size()) < k) {
      const int id = static_cast<int>(workers_.size());
      workers_.emplace_back([this, id] { work(id); });
    }
  }
  bool join() {  // true: joined the open run
    int s = state_.load(std::memory_order_acquire);
    while (s >= 0)
      if (state_.compare_exchange_weak(s, s + 1, std::memory_order_acq_rel)) return true;
    return false;
  }
  void work(int id) {
    t_in_run = true;
    unsigned long seen = 0;
    for (;;) {
      // Spin briefly for the next run (back-to-back recomputations), then sleep.
      const auto until = std::chrono::steady_clock::now() + std::chrono::microseconds(300);
      while (generation_.load(std::memory_order_acquire) == seen &&
             std::chrono::steady_clock::now() < until)
        std::this_thread::yield();
      {
        std::unique_lock<std::mutex> lk(mu_);
        cv_.wait(lk, [&] { return generation_.load() != seen; });
        seen = generation_.load();
        if (stop_) return;
      }
      if (id >= helpers_ || !join()) continue;  // not wanted, or the run is already over
      drain();
      state_.fetch_sub(1, std::memory_order_acq_rel);
    }
  }

  std::atomic<int> threads_{1};
  std::mutex run_mu_;  // one run at a time; others run their tasks themselves
  std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::thread> workers_;
  const std::function<void(int)>* task_ = nullptr;  // written before state_ opens the run
  int n_ = 0;
  std::atomic<int> helpers_{0};
  std::atomic<int> next_{0};
  std::atomic<int> state_{-kClosed};  // >= 0: open, that many helpers in; < 0: closed
  std::atomic<unsigned long> generation_{0};
  bool stop_ = false;
};

}  // namespace

void fork_join(int n, const std::function<void(int)>& task) {
  Pool::get().run(n, task);
}
int fork_join_threads() {
  return Pool::get().threads();
}
void set_fork_join_threads(int n) {
  Pool::get().set_threads(n);
}

}  // namespace pinarray::planners::detail
