// Streamed plans (plan_t.first_item, more) in the daemon on its simulated bus: parts append in
// order, bad parts are rejected and change nothing, latched streams latch once, a stalled
// stream is closed after the timeout, underruns are counted (no burst after one), the
// prediction and the restart after a bus recovery cover the appended frames, and random part
// sequences neither crash the daemon nor make it send a frame it could not encode.
#include <gtest/gtest.h>  // TEST, EXPECT_*, ASSERT_*
#include <unistd.h>       // getpid

#include <atomic>      // std::atomic
#include <cstdio>      // std::printf
#include <chrono>      // std::chrono::milliseconds
#include <functional>  // std::function
#include <memory>      // std::unique_ptr
#include <mutex>       // std::mutex
#include <random>      // std::mt19937_64
#include <string>      // std::string
#include <thread>      // std::thread
#include <vector>      // std::vector

#include "daemon.hpp"                  // Daemon
#include "manual_clock.hpp"            // testing_pa::ManualClock
#include "pinarray/array_state_t.hpp"  // pinarray::array_state_t
#include "pinarray/command_t.hpp"      // pinarray::command_t
#include "pinarray/status_t.hpp"       // pinarray::status_t
#include "plan_validate.hpp"           // validate_plan
#include "pinarray/stream_ack_t.hpp"   // pinarray::stream_ack_t
#include "test_helpers.hpp"            // testing_pa::plan, item, bytes, same

using namespace pinarrayd;

namespace {

struct SentFrame {
  pa_frame f;
  int64_t plan_id;
  int64_t t_ns;
};

constexpr int64_t kMs = 1000000;

// A daemon on the sim bus and a manual clock, every frame it hands to the bus recorded. The
// daemon's timing (slots, stream timeout, status and array periods) is on the manual clock, so
// each check is exact; the simulated wire and LCM keep real time, which only delivers.
struct Rig {
  Config cfg;
  testing_pa::ManualClock clock;
  std::unique_ptr<Daemon> d;
  std::atomic<bool> stop{false};
  std::atomic<bool> finished{false};
  std::thread loop;
  std::mutex mu;
  std::vector<SentFrame> sent;
  explicit Rig(int port_offset, double stream_timeout_s = 0.5) {
    cfg.bus = "sim";
    cfg.lcm_url =
        "udpm://239.255.76.67:" + std::to_string(22000 + (getpid() + port_offset) % 30000) +
        "?ttl=0";
    cfg.realtime = false;
    cfg.t_msg_s = 0.002;
    cfg.array_hz = 100;
    cfg.status_hz = 100;
    cfg.sim_tau_s = 0.005;
    cfg.stream_timeout_s = stream_timeout_s;
    EXPECT_EQ(finish_config(&cfg), "");
    d = std::make_unique<Daemon>(cfg, clock);
    d->set_extra_sent_hook([this](const pa_frame& f, int64_t id, int64_t t) {
      std::lock_guard<std::mutex> lk(mu);
      sent.push_back({f, id, t});
    });
    EXPECT_EQ(d->start(), "");
    loop = std::thread([this] {
      d->run(stop);
      finished = true;
    });
    advance_ms(100);  // the geometry frames go first
    EXPECT_TRUE(drained());
  }
  ~Rig() {
    stop = true;
    while (!finished) clock.advance(25 * kMs);  // run() looks at stop at least every 20 ms
    loop.join();
  }
  void advance_ms(int ms) { clock.advance(ms * kMs); }
  bool wire_done() { return testing_pa::wait_sim_wire_done(*d->sim()); }
  // Step the clock until ok() holds (LCM delivers in real time: a millisecond's sleep a step).
  bool advance_until(const std::function<bool()>& ok, int max_steps = 5000) {
    for (int i = 0; i < max_steps; ++i) {
      if (ok()) return true;
      advance_ms(5);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return ok();
  }
  void send(const pinarray::plan_t& p) {
    const std::vector<uint8_t> b = testing_pa::bytes(p);
    d->handle_plan_bytes(b.data(), b.size());
  }
  std::vector<SentFrame> of_plan(int64_t id) {
    std::lock_guard<std::mutex> lk(mu);
    std::vector<SentFrame> v;
    for (const SentFrame& s : sent)
      if (s.plan_id == id) v.push_back(s);
    return v;
  }
  bool drained() {
    const SchedulerCounters c = d->scheduler().counters();
    return c.queue_depth == 0;
  }
};

std::vector<pinarray::plan_item_t> terms(int n, int from = 0) {
  std::vector<pinarray::plan_item_t> v;
  for (int i = from; i < from + n; ++i)
    v.push_back(testing_pa::item(PA_K_T_RBF, 0, {2000 + 300 * i, 9000 - 250 * i, 60 + i, 40 + i}));
  return v;
}

pinarray::plan_t part(int64_t id, int first_item, std::vector<pinarray::plan_item_t> items,
                      bool more, int8_t display = pinarray::plan_t::DISPLAY_PROGRESSIVE,
                      bool clear_first = true) {
  pinarray::plan_t p = testing_pa::plan(std::move(items), display, clear_first, id);
  p.first_item = first_item;
  p.more = more;
  return p;
}

// The frames a whole plan of these items becomes (what the stream must add up to).
std::vector<pa_frame> whole(std::vector<pinarray::plan_item_t> items, int8_t display,
                            bool clear_first) {
  const PlanResult r = validate_plan(testing_pa::plan(std::move(items), display, clear_first, 99),
                                     Layout::raster(4, 4));
  EXPECT_TRUE(r.ok) << r.reason;
  return r.plan.frames;
}

void expect_frames(const std::vector<SentFrame>& got, const std::vector<pa_frame>& want) {
  ASSERT_EQ(got.size(), want.size());
  for (size_t i = 0; i < want.size(); ++i)
    EXPECT_TRUE(testing_pa::same(got[i].f, want[i])) << "frame " << i;
}

int count_kind(const std::vector<SentFrame>& v, uint8_t kind) {
  int n = 0;
  for (const SentFrame& s : v) {
    pa_msg m{};
    if (pa_decode(&s.f, &m) == PA_OK && m.kind == kind) ++n;
  }
  return n;
}

}  // namespace

TEST(Stream, PartsAppendInOrderAsOnePlan) {
  Rig r(1);
  r.send(part(11, 0, terms(3), true));
  r.send(part(11, 3, terms(2, 3), true));
  r.send(part(11, 5, terms(1, 5), false));
  r.advance_ms(100);  // seven frames at 2 ms
  EXPECT_TRUE(r.drained());
  // CLEAR once, then the six items in order: the frames of the same plan sent whole.
  expect_frames(r.of_plan(11), whole(terms(6), pinarray::plan_t::DISPLAY_PROGRESSIVE, true));
  const DaemonCounters c = r.d->counters();
  EXPECT_EQ(c.plans_rejected, 0) << c.last_reject_reason;
  EXPECT_EQ(c.stream_parts, 2);
  EXPECT_EQ(r.d->scheduler().counters().plans_completed, 1);
}

TEST(Stream, BadPartsAreRejectedAndChangeNothing) {
  Rig r(2);
  // No stream open: a continuation is rejected.
  r.send(part(20, 1, terms(1), true));
  EXPECT_EQ(r.d->counters().plans_rejected, 1);
  EXPECT_NE(r.d->counters().last_reject_reason.find("no streamed plan is open"), std::string::npos)
      << r.d->counters().last_reject_reason;
  EXPECT_EQ(r.d->scheduler().counters().current_plan_id, 0);

  pinarray::plan_t p0 = part(21, 0, terms(2), true);
  p0.t_msg_s = 0.02;  // slow: the checks below happen while it is going out
  r.send(p0);
  r.clock.settle();  // its first frame went; time stands still during the checks below
  const int64_t depth = r.d->scheduler().counters().queue_depth;
  auto cont = [&](int64_t id, int first, int n, bool more) {
    pinarray::plan_t p = part(id, first, terms(n, first), more);
    p.t_msg_s = 0.02;
    return p;
  };
  r.send(cont(22, 2, 1, true));  // another plan_id
  EXPECT_NE(r.d->counters().last_reject_reason.find("the open stream is plan 21"),
            std::string::npos)
      << r.d->counters().last_reject_reason;
  pinarray::plan_t other_display = cont(21, 2, 1, true);
  other_display.display = pinarray::plan_t::DISPLAY_LATCHED;
  r.send(other_display);
  EXPECT_NE(r.d->counters().last_reject_reason.find("differ from its first part"),
            std::string::npos)
      << r.d->counters().last_reject_reason;
  pinarray::plan_t shared = cont(21, 2, 1, true);
  shared.start_utime = 1;
  r.send(shared);
  EXPECT_NE(r.d->counters().last_reject_reason.find("start_utime 0"), std::string::npos);
  pinarray::plan_t bad_field = cont(21, 2, 1, true);
  bad_field.items[0].field[0] = 40000;  // beyond the amplitude's range: would be clamped
  r.send(bad_field);
  EXPECT_NE(r.d->counters().last_reject_reason.find("item 2"), std::string::npos)
      << r.d->counters().last_reject_reason;
  EXPECT_EQ(r.d->counters().plans_rejected, 5);
  EXPECT_EQ(r.d->counters().stream_parts, 0);
  EXPECT_EQ(r.d->scheduler().counters().queue_depth, depth) << "nothing was appended";
  // The right part still continues the stream; after the last part nothing more is taken.
  r.send(cont(21, 2, 1, false));
  EXPECT_EQ(r.d->counters().stream_parts, 1);
  r.send(cont(21, 3, 1, false));  // after its last part: a repeat at best, never appended
  EXPECT_EQ(r.d->counters().stream_parts, 1);
  EXPECT_EQ(r.d->counters().stream_repeats, 1);
  EXPECT_EQ(r.d->counters().plans_rejected, 5);
  r.advance_ms(200);  // four frames at 20 ms
  EXPECT_TRUE(r.drained());
  expect_frames(r.of_plan(21), whole(terms(3), pinarray::plan_t::DISPLAY_PROGRESSIVE, true));
}

// A lossy network: a part that comes ahead of a missing one is held until the missing one comes,
// then both are appended in order; a part or a first part that comes again is ignored (no
// restart, no reject); every step is acknowledged on <plan channel>_ACK for the planner to
// resend what is missing.
TEST(Stream, PartsAheadOfAGapAreHeldAndRepeatsAreIgnoredWithReceipts) {
  Rig r(5);
  struct Acks {
    std::mutex mu;
    std::vector<pinarray::stream_ack_t> got;
    void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::stream_ack_t* a) {
      std::lock_guard<std::mutex> lk(mu);
      got.push_back(*a);
    }
    size_t size() {
      std::lock_guard<std::mutex> lk(mu);
      return got.size();
    }
  } acks;
  lcm::LCM sub(r.cfg.lcm_url);
  ASSERT_TRUE(sub.good());
  sub.subscribe(r.cfg.plan_channel_name() + "_ACK", &Acks::on, &acks);
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) sub.handleTimeout(5);
  });
  auto wait_acks = [&](size_t n) { return r.advance_until([&] { return acks.size() >= n; }); };
  r.send(part(51, 0, terms(2), true));
  ASSERT_TRUE(wait_acks(1));
  r.send(part(51, 4, terms(1, 4), true));  // items 2 and 3 lost
  ASSERT_TRUE(wait_acks(2));
  EXPECT_EQ(r.d->counters().stream_parts_held, 1);
  r.send(part(51, 2, terms(2, 2), true));  // the resend: it and the held part go in
  ASSERT_TRUE(wait_acks(3));
  r.send(part(51, 2, terms(2, 2), true));  // a second resend that crossed the receipt
  r.send(part(51, 0, terms(2), true));     // the first part again: not a new plan
  ASSERT_TRUE(wait_acks(5));
  r.send(part(51, 5, {}, false));
  ASSERT_TRUE(wait_acks(6));
  r.send(part(51, 5, {}, false));  // the last part again, after the stream closed
  ASSERT_TRUE(wait_acks(7));
  done = true;
  rx.join();
  r.advance_ms(100);
  EXPECT_TRUE(r.drained());
  expect_frames(r.of_plan(51), whole(terms(5), pinarray::plan_t::DISPLAY_PROGRESSIVE, true));
  const DaemonCounters c = r.d->counters();
  EXPECT_EQ(c.plans_rejected, 0) << c.last_reject_reason;
  EXPECT_EQ(c.stream_parts, 3);  // 4, held, and 2; the last (empty) part
  EXPECT_EQ(c.stream_repeats, 3);
  EXPECT_EQ(r.d->scheduler().counters().plans_started, 1) << "the repeat did not restart it";
  std::lock_guard<std::mutex> lk(acks.mu);
  ASSERT_EQ(acks.got.size(), 7u);
  auto is = [](const pinarray::stream_ack_t& a, int items, bool gap, bool closed, int held) {
    return a.plan_id == 51 && a.items == items && a.gap == gap && a.closed == closed &&
           a.held == held && a.daemon == "PINARRAY_";
  };
  EXPECT_TRUE(is(acks.got[0], 2, false, false, 0));
  EXPECT_TRUE(is(acks.got[1], 2, true, false, 1)) << "the gap: the part at item 2 is missing";
  EXPECT_TRUE(is(acks.got[2], 5, false, false, 0)) << "filled: 2, 3 and the held 4";
  EXPECT_TRUE(is(acks.got[3], 5, false, false, 0));
  EXPECT_TRUE(is(acks.got[4], 5, false, false, 0));
  EXPECT_TRUE(is(acks.got[5], 5, false, true, 0));
  EXPECT_TRUE(is(acks.got[6], 5, false, true, 0)) << "a repeat after the end: closed";
}

TEST(Stream, LatchedStreamLatchesOnceAfterTheLastPart) {
  Rig r(3);
  const int8_t L = pinarray::plan_t::DISPLAY_LATCHED;
  r.send(part(31, 0, terms(2), true, L, false));
  r.send(part(31, 2, terms(2, 2), true, L, false));
  // Everything so far is out: CLEAR(hold) and four terms, no LATCH yet.
  r.advance_ms(100);
  EXPECT_TRUE(r.drained());
  EXPECT_EQ(r.of_plan(31).size(), 5u);
  EXPECT_EQ(count_kind(r.of_plan(31), PA_K_CTL_LATCH), 0);
  r.send(part(31, 4, terms(1, 4), false, L, false));
  r.advance_ms(100);
  EXPECT_TRUE(r.drained());
  expect_frames(r.of_plan(31), whole(terms(5), L, false));  // CLEAR(1), 5 terms, one LATCH
  EXPECT_EQ(count_kind(r.of_plan(31), PA_K_CTL_LATCH), 1);
  EXPECT_EQ(count_kind(r.of_plan(31), PA_K_CTL_CLEAR), 1);
  EXPECT_EQ(r.d->counters().plans_rejected, 0) << r.d->counters().last_reject_reason;
}

TEST(Stream, StalledStreamIsClosedAfterTheTimeout) {
  Rig r(4, 0.3);
  const int8_t L = pinarray::plan_t::DISPLAY_LATCHED;
  r.send(part(41, 0, terms(3), true, L, false));
  const int64_t t_part = r.clock.mono_ns();
  r.clock.run_until(t_part + 299 * kMs);
  EXPECT_EQ(r.d->counters().streams_timed_out, 0) << "not before the timeout";
  EXPECT_EQ(r.of_plan(41).size(), 4u);
  EXPECT_EQ(count_kind(r.of_plan(41), PA_K_CTL_LATCH), 0);
  // The status loop looks every 10 ms (status_hz 100): closed within that of the timeout.
  r.clock.run_until(t_part + 310 * kMs);
  EXPECT_EQ(r.d->counters().streams_timed_out, 1) << "closed 0.3 s after the last part";
  r.advance_ms(20);
  EXPECT_TRUE(r.drained());
  // Closed as if the last part had come: LATCH once, then nothing more is taken.
  expect_frames(r.of_plan(41), whole(terms(3), L, false));
  r.send(part(41, 3, terms(1, 3), false, L, false));  // too late: taken as a repeat, ignored
  EXPECT_EQ(r.d->counters().stream_parts, 0);
  EXPECT_EQ(r.d->counters().stream_repeats, 1);
  EXPECT_EQ(r.d->counters().streams_timed_out, 1);
  // A progressive stream times out too (no frame added), and a new plan replaces a stream.
  r.send(part(42, 0, terms(1), true));
  r.send(part(43, 0, terms(2), true));
  r.send(part(42, 1, terms(1, 1), false));  // 42 was replaced: ignored (its receipt: closed)
  EXPECT_EQ(r.d->counters().stream_repeats, 2);
  EXPECT_EQ(r.d->counters().stream_parts, 0);
  EXPECT_EQ(r.d->counters().plans_rejected, 0) << r.d->counters().last_reject_reason;
  r.advance_ms(290);
  EXPECT_EQ(r.d->counters().streams_timed_out, 1);
  r.advance_ms(20);
  EXPECT_EQ(r.d->counters().streams_timed_out, 2);
  EXPECT_EQ(count_kind(r.of_plan(43), PA_K_CTL_LATCH), 0);
}

TEST(Stream, UnderrunIsCountedAndTheNextFrameKeepsThePeriod) {
  Rig r(5);
  struct StatusSub {
    std::mutex mu;
    pinarray::status_t last{};
    bool any = false;
    void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::status_t* s) {
      std::lock_guard<std::mutex> lk(mu);
      last = *s;
      any = true;
    }
  } sub;
  lcm::LCM lc(r.cfg.lcm_url);
  lc.subscribe(r.cfg.prefix + "STATUS", &StatusSub::on, &sub);
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) lc.handleTimeout(10);
  });
  r.send(part(51, 0, terms(2), true));
  r.advance_ms(36);  // CLEAR and two terms (6 ms), then 15 periods with nothing to send
  ASSERT_EQ(r.of_plan(51).size(), 3u);
  EXPECT_EQ(r.d->scheduler().counters().stream_underruns, 0) << "counted when the part comes";
  const int64_t t_part = r.clock.mono_ns();
  r.send(part(51, 2, terms(4, 2), false));
  r.advance_ms(30);
  const std::vector<SentFrame> v = r.of_plan(51);
  EXPECT_EQ(r.d->scheduler().counters().stream_underruns, 1);
  const int64_t t_msg = 2 * kMs;
  ASSERT_EQ(v.size(), 7u);
  EXPECT_EQ(v[3].t_ns, t_part) << "the overdue frame goes when its part comes";
  // No burst to make up for the gap: the appended frames go on a fresh T_msg grid.
  for (size_t k = 4; k < v.size(); ++k) EXPECT_EQ(v[k].t_ns - v[k - 1].t_ns, t_msg) << k;
  ASSERT_TRUE(r.advance_until([&] {
    std::lock_guard<std::mutex> lk(sub.mu);
    return sub.any && sub.last.stream_underruns == 1;
  })) << "status_t.stream_underruns";
  done = true;
  rx.join();
}

TEST(Stream, PredictionAndRestartCoverTheAppendedParts) {
  Rig r(6);
  struct ArraySub {
    std::mutex mu;
    pinarray::array_state_t last{};
    void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::array_state_t* a) {
      std::lock_guard<std::mutex> lk(mu);
      last = *a;
    }
    pinarray::array_state_t get() {
      std::lock_guard<std::mutex> lk(mu);
      return last;
    }
  } sub;
  lcm::LCM lc(r.cfg.lcm_url);
  lc.subscribe(r.cfg.prefix + "ARRAY", &ArraySub::on, &sub);
  std::atomic<bool> done{false};
  std::thread rx([&] {
    while (!done) lc.handleTimeout(10);
  });
  // The newest array_state_t published after every frame so far reached the modules.
  auto settled_array = [&]() {
    EXPECT_TRUE(r.wire_done());
    const int64_t after = r.clock.real_ns() / 1000;
    EXPECT_TRUE(r.advance_until([&] { return sub.get().utime > after; }));
    return sub.get();
  };
  pinarray::plan_t p0 = part(61, 0, terms(3), true);
  r.send(p0);
  r.advance_ms(20);
  ASSERT_TRUE(r.drained());
  ASSERT_EQ(r.of_plan(61).size(), 4u);
  const pinarray::array_state_t early = settled_array();
  ASSERT_EQ(early.n, 16);
  pinarray::plan_t p1 = part(61, 3, terms(4, 3), false);
  r.send(p1);
  r.advance_ms(20);
  ASSERT_TRUE(r.drained());
  ASSERT_EQ(r.of_plan(61).size(), 8u);
  const pinarray::array_state_t late = settled_array();
  int differs = 0;
  for (int i = 0; i < 16; ++i) {
    EXPECT_EQ(early.target[i], early.predicted[i]) << "after part 0, cell " << i;
    EXPECT_EQ(late.target[i], late.predicted[i]) << "after the last part, cell " << i;
    if (early.predicted[i] != late.predicted[i]) ++differs;
  }
  EXPECT_GT(differs, 0) << "the appended terms changed the predicted shape";
  // After a bus recovery the whole stream goes out again, appended frames included.
  r.d->scheduler().restart_shape();
  r.advance_ms(40);
  ASSERT_TRUE(r.drained());
  const std::vector<SentFrame> v = r.of_plan(61);
  ASSERT_EQ(v.size(), 16u);
  for (size_t i = 0; i < 8; ++i) EXPECT_TRUE(testing_pa::same(v[i].f, v[i + 8].f)) << i;
  const pinarray::array_state_t again = settled_array();
  for (int i = 0; i < 16; ++i) EXPECT_EQ(again.target[i], late.predicted[i]) << "cell " << i;
  done = true;
  rx.join();
}

// Random part sequences (a few plan ids, first_item right, off by one or anywhere, more set or
// not, mixed display modes, shared starts, fields in and out of range, now and then a CANCEL):
// the daemon neither crashes nor stalls, counts every part as received, and every frame it
// hands to the bus decodes and re-encodes to itself (it never sends what it could not encode).
TEST(Stream, RandomPartSequencesNeverCrashAndSendOnlyExactFrames) {
  Rig r(7, 0.05);
  std::mt19937_64 rng(20261214);
  const int kParts = 3000;
  int next[4] = {0, 0, 0, 0};  // items taken so far per plan id, to make many parts continue
  int appended = 0;            // parts taken that continued a stream
  const int64_t received0 = r.d->counters().plans_received;
  for (int k = 0; k < kParts; ++k) {
    const int id = rng() % 5 ? 1 : 2 + static_cast<int>(rng() % 2);
    // Mostly valid terms; now and then one with a random kind, node or out-of-range field.
    const int n = static_cast<int>(rng() % 12);
    std::vector<pinarray::plan_item_t> items = terms(n, static_cast<int>(rng() % 8));
    for (auto& it : items) {
      if (rng() % 40 == 0) it.kind = static_cast<int16_t>(rng() % 40);
      if (rng() % 40 == 0) it.node = static_cast<int16_t>(rng() % 200);
      if (rng() % 40 == 0) it.field[rng() % 7] = static_cast<int32_t>(static_cast<uint32_t>(rng()));
    }
    int first = 0;
    switch (rng() % 6) {
      case 0:
        first = 0;
        break;
      case 1:
        first = next[id] + 1;
        break;
      case 2:
        first = static_cast<int>(rng() % 5000) - 10;
        break;
      default:
        first = next[id];
    }
    const int8_t display = static_cast<int8_t>(rng() % 10 ? 0 : rng() % 4);
    pinarray::plan_t p = part(id, first, items, rng() % 4 != 0, display, rng() % 10 == 0);
    if (rng() % 32 == 0) p.start_utime = 1;
    const int64_t rejected_before = r.d->counters().plans_rejected;
    r.send(p);
    if (r.d->counters().plans_rejected == rejected_before) {  // taken
      next[id] = first + n;
      appended += first > 0;
    }
    if (k % 50 == 0) r.advance_ms(5);  // frames go
    if (rng() % 200 == 0) {
      pinarray::command_t c{};
      c.utime = 0;
      c.version = pinarray::command_t::VERSION;
      c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
      c.command = pinarray::command_t::CANCEL;
      c.node = 0;
      c.period_s = 0;
      std::vector<uint8_t> b(static_cast<size_t>(c.getEncodedSize()));
      c.encode(b.data(), 0, static_cast<int>(b.size()));
      r.d->handle_command_bytes(b.data(), b.size());
    }
  }
  const DaemonCounters dc = r.d->counters();
  EXPECT_EQ(received0 + kParts, dc.plans_received);
  // Both paths were taken many times: parts accepted (appended or new) and parts rejected.
  const int64_t rejected = dc.plans_rejected;
  std::printf("%d parts: %lld rejected, %d appended\n", kParts, static_cast<long long>(rejected),
              appended);
  EXPECT_GT(rejected, kParts / 10);
  EXPECT_GT(appended, kParts / 20);
  // Still alive: a last whole plan goes out in full.
  r.send(part(9, 0, terms(3), false));
  r.advance_ms(50);
  EXPECT_EQ(r.of_plan(9).size(), 4u);  // CLEAR and three terms
  std::lock_guard<std::mutex> lk(r.mu);
  std::printf("%zu frames sent\n", r.sent.size());
  ASSERT_GT(r.sent.size(), 40u);  // the steps of the clock let the queue drain
  for (const SentFrame& s : r.sent) {
    pa_msg m;
    ASSERT_EQ(PA_OK, pa_decode(&s.f, &m));
    pa_frame back{};
    ASSERT_EQ(PA_OK, pa_encode(&m, &back, nullptr));
    ASSERT_TRUE(testing_pa::same(s.f, back));
  }
}
