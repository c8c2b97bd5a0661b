// Raw SocketCAN latency on vcan with no scheduler of ours in between (same-thread send->receive,
// two-thread ping-pong) and timer wake-up lateness; percentiles for docs/bench/vcan.md.
#include <linux/can.h>      // can_frame, sockaddr_can, can_filter, CAN_RAW
#include <linux/can/raw.h>  // CAN_RAW_FILTER
#include <net/if.h>         // if_nametoindex
#include <poll.h>           // poll
#include <pthread.h>        // pthread_setschedparam
#include <sched.h>          // sched_param, SCHED_FIFO
#include <sys/socket.h>     // socket, bind, setsockopt
#include <unistd.h>         // read, write, close

#include <algorithm>  // std::sort
#include <atomic>     // std::atomic
#include <cerrno>     // errno
#include <chrono>     // std::chrono::steady_clock
#include <cstdint>    // uint32_t, int64_t
#include <cstdio>     // std::printf, std::fprintf
#include <cstdlib>    // std::atoi
#include <cstring>    // std::strerror, std::memcpy, std::strcmp
#include <ctime>      // clock_nanosleep, clock_gettime, TIMER_ABSTIME
#include <thread>     // std::thread
#include <vector>     // std::vector

namespace {

using Clock = std::chrono::steady_clock;

int open_raw(const char* ifname, canid_t only_id) {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return -1;
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(::if_nametoindex(ifname));
  const can_filter f{only_id, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG};
  if (::setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, &f, sizeof f) != 0 ||
      ::bind(fd, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
    ::close(fd);
    return -1;
  }
  return fd;
}

bool send_frame(int fd, canid_t id, uint32_t seq) {
  can_frame f{};
  f.can_id = id;
  f.len = 8;
  std::memcpy(f.data, &seq, sizeof seq);
  return ::write(fd, &f, sizeof f) == static_cast<ssize_t>(sizeof f);
}

bool recv_frame(int fd, uint32_t* seq) {
  pollfd p{fd, POLLIN, 0};
  if (::poll(&p, 1, 2000) != 1) return false;
  can_frame f{};
  if (::read(fd, &f, sizeof f) != static_cast<ssize_t>(sizeof f)) return false;
  std::memcpy(seq, f.data, sizeof *seq);
  return true;
}

void report(const char* what, const char* sched, std::vector<double> us) {
  std::sort(us.begin(), us.end());
  auto q = [&](double p) {
    return us[static_cast<size_t>(p * static_cast<double>(us.size() - 1))];
  };
  double sum = 0;
  for (double v : us) sum += v;
  std::printf(
      "vcan-bench: %s sched=%s n=%zu mean_us=%.1f p50_us=%.1f p90_us=%.1f p99_us=%.1f "
      "max_us=%.1f\n",
      what, sched, us.size(), sum / static_cast<double>(us.size()), q(0.5), q(0.9), q(0.99),
      us.back());
}

bool try_fifo(int prio) {
  sched_param sp{};
  sp.sched_priority = prio;
  return ::pthread_setschedparam(::pthread_self(), SCHED_FIFO, &sp) == 0;
}

double elapsed_us(Clock::time_point t0) {
  return std::chrono::duration<double, std::micro>(Clock::now() - t0).count();
}

// write() on one socket, then read() the same frame on another in the same thread: the kernel
// path alone (CAN core loopback runs in the sender's softirq), no wake-up of anyone.
int same_thread(const char* ifname, int n, const char* sched) {
  const int tx = open_raw(ifname, 0x7F1), rx = open_raw(ifname, 0x101);
  if (tx < 0 || rx < 0) return 1;
  std::vector<double> us;
  us.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n; ++i) {
    uint32_t seq = 0;
    const auto t0 = Clock::now();
    if (!send_frame(tx, 0x101, static_cast<uint32_t>(i)) || !recv_frame(rx, &seq) ||
        seq != static_cast<uint32_t>(i)) {
      std::fprintf(stderr, "same-thread: frame %d lost or out of order\n", i);
      return 1;
    }
    us.push_back(elapsed_us(t0));
  }
  report("send_to_recv_same_thread", sched, us);
  ::close(tx);
  ::close(rx);
  return 0;
}

// Ping on 0x101, a second thread answers with 0x102: two wake-ups, a real round trip.
int ping_pong(const char* ifname, int n, bool fifo) {
  const int ping = open_raw(ifname, 0x102), echo = open_raw(ifname, 0x101);
  if (ping < 0 || echo < 0) return 1;
  std::atomic<bool> ok{true};
  std::thread responder([&] {
    if (fifo) try_fifo(80);
    for (int i = 0; i < n; ++i) {
      uint32_t seq = 0;
      if (!recv_frame(echo, &seq) || !send_frame(echo, 0x102, seq)) {
        ok = false;
        return;
      }
    }
  });
  if (fifo) try_fifo(80);
  std::vector<double> us;
  us.reserve(static_cast<size_t>(n));
  for (int i = 0; i < n && ok; ++i) {
    uint32_t seq = 0;
    const auto t0 = Clock::now();
    if (!send_frame(ping, 0x101, static_cast<uint32_t>(i)) || !recv_frame(ping, &seq) ||
        seq != static_cast<uint32_t>(i)) {
      std::fprintf(stderr, "ping-pong: frame %d lost or out of order\n", i);
      ok = false;
      break;
    }
    us.push_back(elapsed_us(t0));
  }
  responder.join();
  ::close(ping);
  ::close(echo);
  if (!ok) return 1;
  report("ping_pong_round_trip", fifo ? "fifo80" : "other", us);
  return 0;
}

// A 1 ms period on absolute CLOCK_MONOTONIC deadlines, as the daemon's scheduler sleeps: how
// late each wake-up is. Bounds what any period measurement on this machine can show.
int timer_lateness(int n, const char* sched) {
  std::vector<double> us;
  us.reserve(static_cast<size_t>(n));
  timespec next{};
  ::clock_gettime(CLOCK_MONOTONIC, &next);
  for (int i = 0; i < n; ++i) {
    next.tv_nsec += 1000000;
    if (next.tv_nsec >= 1000000000) {
      next.tv_nsec -= 1000000000;
      ++next.tv_sec;
    }
    while (::clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next, nullptr) == EINTR) {
    }
    timespec now{};
    ::clock_gettime(CLOCK_MONOTONIC, &now);
    us.push_back(static_cast<double>(now.tv_sec - next.tv_sec) * 1e6 +
                 static_cast<double>(now.tv_nsec - next.tv_nsec) / 1e3);
  }
  report("timer_wakeup_lateness_1ms", sched, us);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const char* ifname = "vcan0";
  int n = 5000;
  for (int i = 1; i < argc; ++i) {
    if (!std::strcmp(argv[i], "-n") && i + 1 < argc) {
      n = std::atoi(argv[++i]);
    } else if (!std::strcmp(argv[i], "-i") && i + 1 < argc) {
      ifname = argv[++i];
    } else {
      std::fprintf(stderr, "usage: %s [-n frames] [-i vcan0]\n", argv[0]);
      return 2;
    }
  }
  const int probe = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (probe < 0 || ::if_nametoindex(ifname) == 0) {
    std::fprintf(stderr, "vcan_raw_rtt: no AF_CAN or no %s: %s\n", ifname, std::strerror(errno));
    return 2;
  }
  ::close(probe);
  int rc = same_thread(ifname, n, "other");
  rc |= ping_pong(ifname, n, false);
  rc |= timer_lateness(n / 2, "other");
  // SCHED_FIFO where permitted (root in the VM): what the daemon's sending thread would get.
  sched_param keep{};
  int policy = 0;
  ::pthread_getschedparam(::pthread_self(), &policy, &keep);
  if (try_fifo(80)) {
    rc |= same_thread(ifname, n, "fifo80");
    rc |= timer_lateness(n / 2, "fifo80");
    ::pthread_setschedparam(::pthread_self(), policy, &keep);
    rc |= ping_pong(ifname, n, true);
  } else {
    std::printf("vcan-bench: SCHED_FIFO not permitted, skipped the fifo runs\n");
  }
  return rc;
}
