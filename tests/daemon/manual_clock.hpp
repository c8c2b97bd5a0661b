// A clock the test moves: time stands still until the test steps it, and a step goes to the
// earliest deadline a waiting thread asked for only once every waiter is blocked with nothing
// to do — so the daemon's timing logic is tested exactly, however loaded the host.
#pragma once

#include <condition_variable>  // std::condition_variable
#include <cstdint>             // int64_t
#include <memory>              // std::unique_ptr
#include <mutex>               // std::mutex
#include <vector>              // std::vector

#include "clock.hpp"    // Clock, Waiter
#include "sim_bus.hpp"  // SimBus

namespace testing_pa {

class ManualClock : public pinarrayd::Clock {
 public:
  // Starts at start_ns on its monotonic scale; real_ns() is mono_ns() + real_offset_ns.
  explicit ManualClock(int64_t start_ns = 1000000000000LL,
                       int64_t real_offset_ns = 1700000000000000000LL);
  ~ManualClock() override;

  int64_t mono_ns() const override;
  int64_t real_ns() const override;
  std::unique_ptr<pinarrayd::Waiter> make_waiter() override;

  // Wait (in real time, at most a few seconds, else the test fails with a message) until every
  // live waiter is blocked on a deadline still ahead with none of its descriptors readable.
  void settle();
  // Settle, then move to the earliest deadline of the blocked waiters (and wake those due).
  // The time moved to, or -1 when no waiter is blocked on a deadline.
  int64_t step();
  // Step until the earliest deadline is after t, then settle at t (waking what is due at t).
  void run_until(int64_t t);
  void advance(int64_t dt) { run_until(mono_ns() + dt); }
  // Jump to t at once, as a host that did not run anything meanwhile (a stall): waiters whose
  // deadlines passed wake late, all together.
  void jump_to(int64_t t);

 private:
  struct Slot;
  class ManualWaiter;
  friend class ManualWaiter;
  void set_now_locked(int64_t t);
  bool settled_locked();

  mutable std::mutex mu_;
  std::condition_variable cv_;
  int64_t now_;
  int64_t real_offset_;
  std::vector<Slot*> slots_;
};

// The simulated wire keeps real time: wait (a hang guard of 20 s, not a bound) until every frame
// handed to it has crossed the wire, so its modules have them, however slow the host.
bool wait_sim_wire_done(const pinarrayd::SimBus& bus);

}  // namespace testing_pa
