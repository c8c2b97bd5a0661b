// A soak of pinarrayd under ASan/UBSan: the whole daemon (built again with the sanitizers) on its
// simulated bus at line rate (bus-limited, 1 Mbit/s), fed ~100 LCM messages a second for
// --seconds: valid and invalid plans, streams with gaps, repeats and abandoned ends, commands,
// garbage on every channel, and a client process (streaming parts) stopped with SIGSTOP for a
// second every five. Every frame handed to the bus must decode, and the frames of each plan must
// be that plan's frames in order (a prefix: a newer plan, a cancel or an e-stop may cut it).
// Prints the figures (docs/benchmarks.md, *Soak*); exit 1 on any error. A sanitizer report
// aborts the run (ASAN_OPTIONS=abort_on_error=1, UBSAN_OPTIONS=halt_on_error=1).
#include <signal.h>     // kill, SIGSTOP, SIGCONT, SIGKILL
#include <sys/prctl.h>  // prctl, PR_SET_PDEATHSIG
#include <sys/wait.h>   // waitpid
#include <unistd.h>     // fork, getpid, _exit

#include <atomic>   // std::atomic
#include <chrono>   // std::chrono
#include <cstdio>   // std::printf, std::fopen
#include <cstring>  // std::memcmp, std::strncmp
#include <map>      // std::map
#include <mutex>    // std::mutex
#include <random>   // std::mt19937_64
#include <string>   // std::string
#include <thread>   // std::thread
#include <vector>   // std::vector

#include <CLI/CLI.hpp>  // CLI::App

#include "daemon.hpp"              // Daemon
#include "pinarray/command_t.hpp"  // pinarray::command_t
#include "plan_validate.hpp"       // plan_from_bytes
#include "test_helpers.hpp"        // testing_pa::item, plan, bytes

using namespace pinarrayd;
using Steady = std::chrono::steady_clock;

namespace {

long rss_kb() {
  FILE* f = std::fopen("/proc/self/status", "r");
  if (!f) return -1;
  char line[256];
  long kb = -1;
  while (std::fgets(line, sizeof(line), f))
    if (std::strncmp(line, "VmRSS:", 6) == 0) kb = std::atol(line + 6);
  std::fclose(f);
  return kb;
}

// What each plan must put on the bus, checked frame by frame on the sending thread.
struct Checker {
  std::mutex mu;
  struct Expect {
    std::vector<pa_frame> frames;
    size_t pos = 0;
  };
  std::map<int64_t, Expect> plans;  // by plan_id (only the driver's own: the client's are not)
  long frames = 0, plan_frames = 0, undecodable = 0, out_of_order = 0, beyond_end = 0;
  void expect(int64_t id, const std::vector<pa_frame>& f) {
    std::lock_guard<std::mutex> lk(mu);
    Expect& e = plans[id];
    e.frames.insert(e.frames.end(), f.begin(), f.end());
    while (plans.size() > 256) plans.erase(plans.begin());  // ids only grow
  }
  void sent(const pa_frame& f, int64_t id) {
    pa_msg m;
    std::lock_guard<std::mutex> lk(mu);
    ++frames;
    if (pa_decode(&f, &m) != PA_OK) ++undecodable;
    auto it = plans.find(id);
    if (id == 0 || it == plans.end()) return;
    ++plan_frames;
    Expect& e = it->second;
    if (e.pos >= e.frames.size()) {
      ++beyond_end;
    } else if (!testing_pa::same(f, e.frames[e.pos])) {
      if (out_of_order < 5) {
        int at = -1;
        for (size_t k = 0; k < e.frames.size(); ++k)
          if (testing_pa::same(f, e.frames[k])) at = static_cast<int>(k);
        std::fprintf(stderr, "soak: plan %lld frame %zu of %zu is its frame %d (id 0x%x)\n",
                     static_cast<long long>(id), e.pos, e.frames.size(), at, f.id);
      }
      ++out_of_order;
    }
    ++e.pos;
  }
};

pinarray::plan_item_t random_item(std::mt19937_64& rng, bool bad) {
  const int32_t a = static_cast<int32_t>(rng() % 20000) - 10000;
  pinarray::plan_item_t it =
      testing_pa::item(PA_K_T_RBF, 0,
                       {a, static_cast<int32_t>(2000 + rng() % 60000),
                        static_cast<int32_t>(rng() % 256), static_cast<int32_t>(rng() % 256)});
  if (bad) it.field[rng() % 4] = static_cast<int32_t>(rng());  // most likely out of range
  return it;
}

pinarray::plan_t random_plan(std::mt19937_64& rng, int64_t id, int n, bool bad) {
  std::vector<pinarray::plan_item_t> items;
  for (int i = 0; i < n; ++i) items.push_back(random_item(rng, bad && i == n / 2));
  const int8_t display = static_cast<int8_t>(rng() % 3);
  // clear_first with DISPLAY_RAW is an error (raw adds nothing to clear).
  const bool clear = display != pinarray::plan_t::DISPLAY_RAW && rng() % 2 == 0;
  return testing_pa::plan(items, display, clear, id);
}

std::vector<uint8_t> garbage(std::mt19937_64& rng) {
  std::vector<uint8_t> b(rng() % 300);
  for (uint8_t& x : b) x = static_cast<uint8_t>(rng());
  return b;
}

// The client that gets stopped: streams plans in parts every 2 ms, forever.
[[noreturn]] void client(const std::string& url, const std::string& channel) {
  prctl(PR_SET_PDEATHSIG, SIGKILL);  // never outlives the soak, however it ends
  lcm::LCM lc(url);
  std::mt19937_64 rng(7);
  for (int64_t id = 1000000000;; ++id) {
    std::this_thread::sleep_for(std::chrono::milliseconds(400));  // a stream, then a pause
    for (int k = 0; k < 50; ++k) {
      pinarray::plan_t p = random_plan(rng, id, 4, false);
      p.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
      p.clear_first = false;
      p.first_item = 4 * k;
      p.more = k < 49;
      lc.publish(channel, &p);
      std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pinarrayd soak under the sanitizers"};
  double seconds = 60;
  double rate = 100;
  uint64_t seed = 20261221;
  app.add_option("--seconds", seconds, "how long to run");
  app.add_option("--rate", rate, "messages per second from the driver");
  app.add_option("--seed", seed, "random seed");
  CLI11_PARSE(app, argc, argv);

  Config cfg;
  cfg.bus = "sim";
  cfg.mode = "bus-limited";
  cfg.bitrate = 1000000;
  cfg.realtime = false;
  cfg.array_hz = 30;
  cfg.stream_timeout_s = 0.2;
  cfg.lcm_url = "udpm://239.255.76.67:" + std::to_string(24000 + getpid() % 30000) +
                "?ttl=0&recv_buf_size=4194304";
  if (const std::string e = finish_config(&cfg); !e.empty()) {
    std::fprintf(stderr, "soak: %s\n", e.c_str());
    return 2;
  }
  // Before any thread: the client is a process of its own.
  const pid_t child = fork();
  if (child == 0) client(cfg.lcm_url, cfg.plan_channel_name());

  Checker check;
  Daemon d(cfg);
  d.set_extra_sent_hook([&](const pa_frame& f, int64_t id, int64_t) { check.sent(f, id); });
  if (const std::string e = d.start(); !e.empty()) {
    std::fprintf(stderr, "soak: daemon did not start: %s\n", e.c_str());
    kill(child, SIGKILL);
    return 2;
  }
  std::atomic<bool> stop{false};
  std::thread loop([&] { d.run(stop); });
  lcm::LCM pub(cfg.lcm_url);
  std::mt19937_64 rng(seed);
  const std::string plan_ch = cfg.plan_channel_name(), cmd_ch = cfg.command_channel_name();
  const std::vector<std::string> other = {cfg.prefix + "STATUS", cfg.prefix + "FEEDBACK",
                                          plan_ch + "_ACK", "PINARRAY_SHAPE"};
  std::map<std::string, long> sent;  // what the driver sent, by kind
  long driver_errors = 0;
  int64_t next_id = 1;
  // The open stream: its id, the next item, the parts held back to send later (gaps).
  int64_t s_id = 0;
  int s_next = 0;
  std::vector<pinarray::plan_t> s_later;
  long rss_start = 0;
  const auto t0 = Steady::now();
  auto next_stop = t0 + std::chrono::seconds(5);
  auto next_pause = t0 + std::chrono::seconds(3);
  bool stopped = false;
  const auto period = std::chrono::duration<double>(1.0 / rate);
  auto next = t0;
  while (Steady::now() - t0 < std::chrono::duration<double>(seconds)) {
    next += std::chrono::duration_cast<Steady::duration>(period);
    std::this_thread::sleep_until(next);
    if (rss_start == 0 && Steady::now() - t0 > std::chrono::seconds(2)) rss_start = rss_kb();
    if (Steady::now() >= next_stop) {  // the client: stopped for 1 s every 5 s
      kill(child, stopped ? SIGCONT : SIGSTOP);
      stopped = !stopped;
      next_stop += std::chrono::seconds(stopped ? 1 : 4);
      ++sent[stopped ? "client SIGSTOP" : "client SIGCONT"];
    }
    if (s_id != 0 && Steady::now() >= next_pause) {
      // Nothing for longer than the stream timeout with a stream open: it times out.
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
      next = Steady::now();
      next_pause += std::chrono::seconds(10);
      ++sent["pause with a stream open"];
    }
    const unsigned r = static_cast<unsigned>(rng() % 100);
    if (r < 10) {  // a valid whole plan
      const pinarray::plan_t p =
          random_plan(rng, next_id++, 1 + static_cast<int>(rng() % 300), false);
      const std::vector<uint8_t> b = testing_pa::bytes(p);
      const PlanResult v = plan_from_bytes(b.data(), b.size(), cfg.layout);
      if (!v.ok) {
        std::fprintf(stderr, "soak: a plan meant to be valid is not: %s\n", v.reason.c_str());
        ++driver_errors;
        break;
      }
      check.expect(p.plan_id, v.plan.frames);
      pub.publish(plan_ch, b.data(), static_cast<unsigned>(b.size()));
      ++sent["plan, valid"];
    } else if (r < 50) {  // a stream: open one, or its next part (sometimes held back, repeated)
      if (s_id == 0 || rng() % 20 == 0) {
        s_id = next_id++;
        s_next = 0;
        s_later.clear();
      }
      pinarray::plan_t p = random_plan(rng, s_id, 1 + static_cast<int>(rng() % 40), false);
      p.display = pinarray::plan_t::DISPLAY_PROGRESSIVE;
      p.clear_first = s_next == 0;
      p.first_item = s_next;
      p.more = rng() % 12 != 0;
      const std::vector<uint8_t> b = testing_pa::bytes(p);
      const PlanResult v = plan_from_bytes(b.data(), b.size(), cfg.layout);
      check.expect(p.plan_id, v.plan.frames);
      s_next += p.num_items;
      const unsigned what = static_cast<unsigned>(rng() % 10);
      // Held back parts go one stream message after the part that follows them: the daemon
      // holds that one meanwhile (a gap, as a lost part resent a little later).
      std::vector<pinarray::plan_t> late;
      late.swap(s_later);
      if (what == 0 && p.first_item > 0 && p.more) {
        s_later.push_back(p);  // held back: the next part comes first (a gap), this one later
        ++sent["stream part, held back"];
      } else {
        pub.publish(plan_ch, &p);
        ++sent["stream part"];
        if (what == 1 && (p.first_item > 0 || p.more)) {
          // A repeat (of a stream part: a whole plan sent again is shown again from its start)
          pub.publish(plan_ch, &p);
          ++sent["stream part, repeated"];
        }
      }
      for (const pinarray::plan_t& l : late) pub.publish(plan_ch, &l);
      if (!p.more) s_id = 0;  // the last part (or, with a part held back, a stream timing out)
    } else if (r < 62) {      // an invalid plan
      const unsigned how = static_cast<unsigned>(rng() % 4);
      pinarray::plan_t p = random_plan(rng, next_id++, 1 + static_cast<int>(rng() % 50), how == 0);
      if (how == 1) p.layout_hash ^= 0x5a5a;
      if (how == 2) p.t_msg_s = -1;
      std::vector<uint8_t> b = testing_pa::bytes(p);
      if (how == 3) b.resize(b.size() / 2);
      pub.publish(plan_ch, b.data(), static_cast<unsigned>(b.size()));
      ++sent[how == 0   ? "plan, field out of range"
             : how == 1 ? "plan, another layout hash"
             : how == 2 ? "plan, bad t_msg"
                        : "plan, truncated"];
    } else if (r < 77) {  // a command
      pinarray::command_t c{};
      c.version = pinarray::command_t::VERSION;
      c.layout_hash = static_cast<int32_t>(PA_LAYOUT_HASH);
      const int8_t cmds[] = {pinarray::command_t::ENABLE,  pinarray::command_t::HOME,
                             pinarray::command_t::CLEAR,   pinarray::command_t::HOLD,
                             pinarray::command_t::CANCEL,  pinarray::command_t::ESTOP_RESET,
                             pinarray::command_t::FEEDBACK};
      c.command = rng() % 50 == 0 ? pinarray::command_t::ESTOP : cmds[rng() % 7];
      c.node = static_cast<int16_t>(rng() % 4 == 0 ? rng() % 200 : 0);  // some out of range
      c.period_s = 0.1;
      if (rng() % 8 == 0) c.layout_hash ^= 1;
      pub.publish(cmd_ch, &c);
      ++sent["command"];
    } else {  // garbage, on every channel
      const std::vector<uint8_t> g = garbage(rng);
      const unsigned ch = static_cast<unsigned>(rng() % 6);
      const std::string& name = ch == 0 ? plan_ch : ch == 1 ? cmd_ch : other[ch - 2];
      pub.publish(name, g.data(), static_cast<unsigned>(g.size()));
      ++sent["garbage"];
    }
  }
  if (stopped) kill(child, SIGCONT);
  kill(child, SIGKILL);
  waitpid(child, nullptr, 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(500));  // the last messages handled
  stop = true;
  loop.join();
  const long rss_end = rss_kb();
  const DaemonCounters c = d.counters();
  const SchedulerCounters sc = d.scheduler().counters();
  long total = 0;
  std::printf("soak: %.0f s, %.0f messages/s from the driver, seed %llu\n", seconds, rate,
              static_cast<unsigned long long>(seed));
  for (const auto& [what, n] : sent) {
    std::printf("  sent: %-28s %ld\n", what.c_str(), n);
    total += n;
  }
  std::printf(
      "  daemon: plans received %lld (rejected %lld; last reason: %s), commands %lld, stream "
      "parts %lld, repeats %lld, held %lld, timeouts %lld, on the worker %lld, superseded %lld, "
      "receipts %lld\n",
      static_cast<long long>(c.plans_received), static_cast<long long>(c.plans_rejected),
      c.last_reject_reason.c_str(), static_cast<long long>(c.commands_received),
      static_cast<long long>(c.stream_parts), static_cast<long long>(c.stream_repeats),
      static_cast<long long>(c.stream_parts_held), static_cast<long long>(c.streams_timed_out),
      static_cast<long long>(c.plans_offloaded), static_cast<long long>(c.plans_superseded),
      static_cast<long long>(c.stream_acks));
  std::printf(
      "  bus: frames sent %lld (plan frames %lld, checked %ld), undecodable %ld, out of order "
      "%ld, beyond the plan's end %ld; RSS %ld kB at 2 s, %ld kB at the end\n",
      static_cast<long long>(sc.frames_sent), static_cast<long long>(sc.plan_frames_sent),
      check.plan_frames, check.undecodable, check.out_of_order, check.beyond_end, rss_start,
      rss_end);
  const bool ok = driver_errors == 0 && check.undecodable == 0 && check.out_of_order == 0 &&
                  check.beyond_end == 0 && check.plan_frames > 0 && c.plans_received > 0 &&
                  c.plans_rejected > 0;
  std::printf("soak: %s\n",
              ok ? "ok (no sanitizer report: it would have aborted the run)" : "FAILED");
  return ok ? 0 : 1;
}
