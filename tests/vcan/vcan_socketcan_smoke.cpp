// SocketCAN smoke test on real vcan: the raw-socket features the daemon relies on, and every
// pinarray message kind through pa_encode -> vcan0 -> pa_decode. Skips without AF_CAN.
#include <gtest/gtest.h>  // TEST_F, EXPECT_*, GTEST_SKIP

#include <fcntl.h>             // fcntl, O_NONBLOCK
#include <linux/can.h>         // can_frame, sockaddr_can, can_filter, CAN_RAW, CAN_*_FLAG
#include <linux/can/error.h>   // CAN_ERR_CRTL, CAN_ERR_BUSOFF, CAN_ERR_DLC, CAN_ERR_CRTL_RX_PASSIVE
#include <linux/can/raw.h>     // CAN_RAW_FILTER, CAN_RAW_ERR_FILTER, CAN_RAW_LOOPBACK, ...
#include <linux/net_tstamp.h>  // SOF_TIMESTAMPING_RX_SOFTWARE, SOF_TIMESTAMPING_SOFTWARE
#include <net/if.h>            // if_nametoindex
#include <poll.h>              // poll, POLLIN
#include <sched.h>             // sched_getcpu, sched_setaffinity, cpu_set_t
#include <sys/socket.h>        // socket, bind, recvmsg, setsockopt, CMSG_*
#include <unistd.h>            // close, write

#include <lcm/lcm-cpp.hpp>  // lcm::LCM, lcm::ReceiveBuffer

#include <cerrno>    // errno, EAFNOSUPPORT, EAGAIN
#include <cstdint>   // uint8_t, uint32_t, int64_t
#include <cstring>   // std::memcpy, std::memcmp, std::strerror
#include <ctime>     // clock_gettime, timespec
#include <optional>  // std::optional
#include <random>    // std::mt19937, std::uniform_int_distribution
#include <set>       // std::set
#include <string>    // std::string
#include <vector>    // std::vector

#include "pinarray/protocol.h"  // pa_encode, pa_decode, pa_frame, pa_msg, PA_KINDS, PA_FIELDS

namespace {

// A frame that should arrive does so in microseconds; this bound only turns a lost frame into a
// failure instead of a hang (the VM under software emulation is ~10x slower than the host).
constexpr int kRecvTimeoutMs = 5000;

// Why the SocketCAN tests cannot run here, or "" when they can.
std::string can_unavailable(const std::vector<const char*>& ifaces) {
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) {
    if (errno == EAFNOSUPPORT) {
      return "this kernel has no AF_CAN (CONFIG_CAN unset): the test runs in the vcan VM, "
             "tests/vcan/run.sh";
    }
    return std::string("socket(PF_CAN): ") + std::strerror(errno);
  }
  ::close(fd);
  for (const char* name : ifaces) {
    if (::if_nametoindex(name) == 0) {
      return std::string(name) + " missing (sudo ip link add dev " + name +
             " type vcan && sudo ip link set " + name + " up)";
    }
  }
  return "";
}

struct Received {
  can_frame frame{};
  int ifindex = 0;
  int flags = 0;                        // msg_flags: MSG_CONFIRM marks our own frame echoed back
  std::optional<timeval> tv;            // SO_TIMESTAMP
  std::optional<timespec> ts;           // SO_TIMESTAMPNS
  std::optional<timespec> ts_software;  // SO_TIMESTAMPING, software receive stamp
  uint32_t drops = 0;                   // SO_RXQ_OVFL; absent means 0
};

// One raw CAN socket, bound to one interface (or to all with ifname == nullptr).
class RawSocket {
 public:
  explicit RawSocket(const char* ifname) {
    fd_ = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
    if (fd_ < 0) {
      ADD_FAILURE() << "socket(PF_CAN): " << std::strerror(errno);
      return;
    }
    sockaddr_can addr{};
    addr.can_family = AF_CAN;
    addr.can_ifindex = ifname ? static_cast<int>(::if_nametoindex(ifname)) : 0;
    if (::bind(fd_, reinterpret_cast<const sockaddr*>(&addr), sizeof addr) != 0) {
      ADD_FAILURE() << "bind(" << (ifname ? ifname : "any") << "): " << std::strerror(errno);
    }
  }
  ~RawSocket() {
    if (fd_ >= 0) ::close(fd_);
  }
  RawSocket(const RawSocket&) = delete;
  RawSocket& operator=(const RawSocket&) = delete;

  int fd() const { return fd_; }

  template <typename T>
  void set(int level, int opt, const T& value) {
    ASSERT_EQ(::setsockopt(fd_, level, opt, &value, sizeof value), 0)
        << "setsockopt(" << level << ", " << opt << "): " << std::strerror(errno);
  }
  void set_filters(const std::vector<can_filter>& filters) {
    ASSERT_EQ(::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, filters.data(),
                           static_cast<socklen_t>(filters.size() * sizeof(can_filter))),
              0)
        << std::strerror(errno);
  }

  void send(const can_frame& f) {
    ASSERT_EQ(::write(fd_, &f, sizeof f), static_cast<ssize_t>(sizeof f)) << std::strerror(errno);
  }

  // The next frame, or nothing after timeout_ms.
  std::optional<Received> recv(int timeout_ms = kRecvTimeoutMs) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return std::nullopt;
    return recv_now();
  }

  // A frame already queued, or nothing (non-blocking).
  std::optional<Received> recv_now() {
    Received r;
    sockaddr_can from{};
    iovec iov{&r.frame, sizeof r.frame};
    alignas(cmsghdr) char control[512];
    msghdr msg{};
    msg.msg_name = &from;
    msg.msg_namelen = sizeof from;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = control;
    msg.msg_controllen = sizeof control;
    const ssize_t n = ::recvmsg(fd_, &msg, MSG_DONTWAIT);
    if (n < 0) {
      EXPECT_TRUE(errno == EAGAIN || errno == EWOULDBLOCK) << std::strerror(errno);
      return std::nullopt;
    }
    EXPECT_EQ(n, static_cast<ssize_t>(sizeof(can_frame)));
    EXPECT_EQ(msg.msg_flags & MSG_CTRUNC, 0) << "control data truncated";
    r.ifindex = from.can_ifindex;
    r.flags = msg.msg_flags;
    for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
      if (c->cmsg_level != SOL_SOCKET) continue;
      if (c->cmsg_type == SO_TIMESTAMP) {
        timeval tv;
        std::memcpy(&tv, CMSG_DATA(c), sizeof tv);
        r.tv = tv;
      } else if (c->cmsg_type == SO_TIMESTAMPNS) {
        timespec ts;
        std::memcpy(&ts, CMSG_DATA(c), sizeof ts);
        r.ts = ts;
      } else if (c->cmsg_type == SO_TIMESTAMPING) {
        timespec three[3];  // [0] software, [1] deprecated, [2] hardware
        std::memcpy(three, CMSG_DATA(c), sizeof three);
        r.ts_software = three[0];
      } else if (c->cmsg_type == SO_RXQ_OVFL) {
        std::memcpy(&r.drops, CMSG_DATA(c), sizeof r.drops);
      }
    }
    return r;
  }

 private:
  int fd_ = -1;
};

can_frame make_frame(canid_t id, std::vector<uint8_t> data) {
  can_frame f{};
  f.can_id = id;
  f.len = static_cast<uint8_t>(data.size());
  std::memcpy(f.data, data.data(), data.size());
  return f;
}

can_frame to_can(const pa_frame& p) {
  can_frame f{};
  f.can_id = p.id;
  f.len = p.dlc;
  std::memcpy(f.data, p.data, sizeof p.data);
  return f;
}

pa_frame to_pa(const can_frame& f) {
  pa_frame p{};
  p.id = static_cast<uint16_t>(f.can_id & CAN_SFF_MASK);
  p.dlc = f.len;
  std::memcpy(p.data, f.data, sizeof p.data);
  return p;
}

// Identifiers of the frames that arrive, up to and including the one with id `last`.
std::vector<canid_t> ids_until(RawSocket& s, canid_t last) {
  std::vector<canid_t> ids;
  while (auto r = s.recv()) {
    ids.push_back(r->frame.can_id);
    if (r->frame.can_id == last) break;
  }
  return ids;
}

int64_t ns(const timespec& t) {
  return int64_t{t.tv_sec} * 1000000000 + t.tv_nsec;
}
timespec realtime_now() {
  timespec t{};
  ::clock_gettime(CLOCK_REALTIME, &t);
  return t;
}

// Keep this thread (and so every frame it sends through the loopback path) on one CPU: the
// kernel's per-CPU receive backlog is then FIFO, which the drop-counter test needs.
void pin_to_current_cpu() {
  cpu_set_t set;
  CPU_ZERO(&set);
  CPU_SET(static_cast<size_t>(::sched_getcpu()), &set);
  ASSERT_EQ(::sched_setaffinity(0, sizeof set, &set), 0) << std::strerror(errno);
}

class Vcan : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = can_unavailable({"vcan0"});
    if (!why.empty()) {
      GTEST_SKIP() << why;
    }
  }
};

TEST_F(Vcan, OwnMessagesAndLoopbackSwitch) {
  RawSocket a("vcan0"), b("vcan0"), c("vcan0");
  a.set(SOL_CAN_RAW, CAN_RAW_RECV_OWN_MSGS, 1);

  a.send(make_frame(0x123, {1, 2, 3}));
  auto at_b = b.recv();
  ASSERT_TRUE(at_b);
  EXPECT_EQ(at_b->frame.can_id, 0x123u);
  EXPECT_EQ(at_b->frame.len, 3);
  EXPECT_EQ(at_b->frame.data[2], 3);
  EXPECT_EQ(at_b->flags & MSG_CONFIRM, 0) << "another socket's frame is not a confirmation";
  auto at_a = a.recv();
  ASSERT_TRUE(at_a) << "CAN_RAW_RECV_OWN_MSGS: the sender gets its own frame back";
  EXPECT_EQ(at_a->frame.can_id, 0x123u);
  EXPECT_NE(at_a->flags & MSG_CONFIRM, 0) << "own frame carries MSG_CONFIRM";

  // Loopback off: the next frame from a reaches no local socket; c's marker shows b is live.
  a.set(SOL_CAN_RAW, CAN_RAW_LOOPBACK, 0);
  a.send(make_frame(0x124, {4}));
  c.send(make_frame(0x125, {5}));
  EXPECT_EQ(ids_until(b, 0x125), (std::vector<canid_t>{0x125}));
}

TEST_F(Vcan, FiltersSelectTermsAndFeedback) {
  RawSocket a("vcan0"), terms_fb("vcan0"), not_terms("vcan0");
  // A standard-frame filter must include CAN_EFF_FLAG and CAN_RTR_FLAG in the mask, or an
  // extended or remote frame with the same low bits passes too.
  constexpr canid_t kSff = CAN_EFF_FLAG | CAN_RTR_FLAG;
  terms_fb.set_filters({{PA_FILTER_TERMS_ID, PA_FILTER_TERMS_MASK | kSff},
                        {PA_ID(PA_FC_FEEDBACK, 0), 0x780u | kSff}});
  not_terms.set_filters({{PA_FILTER_TERMS_ID | CAN_INV_FILTER, PA_FILTER_TERMS_MASK}});

  const std::vector<canid_t> sent = {PA_ID(PA_FC_SETPOINT, 3),
                                     PA_ID(PA_FC_TERM, 1),
                                     PA_ID(PA_FC_CONFIG, 1),
                                     PA_ID(PA_FC_FEEDBACK, 5),
                                     PA_ID(PA_FC_HEARTBEAT, 5),
                                     PA_ID(PA_FC_TERM, 0x45),
                                     CAN_EFF_FLAG | PA_ID(PA_FC_TERM, 1),
                                     CAN_RTR_FLAG | PA_ID(PA_FC_TERM, 2),
                                     PA_ID(PA_FC_FEEDBACK, 127),
                                     PA_ID(PA_FC_ESTOP, 0)};
  for (canid_t id : sent) a.send(make_frame(id, {0, 0, 0, 0, 0, 0, 0, 0}));
  const canid_t marker = PA_ID(PA_FC_TERM, 6);  // passes the first filter, not the second
  const canid_t marker2 = PA_ID(PA_FC_ESTOP, 1);
  a.send(make_frame(marker, {}));
  a.send(make_frame(marker2, {}));

  EXPECT_EQ(ids_until(terms_fb, marker),
            (std::vector<canid_t>{PA_ID(PA_FC_TERM, 1), PA_ID(PA_FC_FEEDBACK, 5),
                                  PA_ID(PA_FC_TERM, 0x45), PA_ID(PA_FC_FEEDBACK, 127), marker}));
  EXPECT_EQ(ids_until(not_terms, marker2),
            (std::vector<canid_t>{PA_ID(PA_FC_SETPOINT, 3), PA_ID(PA_FC_CONFIG, 1),
                                  PA_ID(PA_FC_FEEDBACK, 5), PA_ID(PA_FC_HEARTBEAT, 5),
                                  PA_ID(PA_FC_FEEDBACK, 127), PA_ID(PA_FC_ESTOP, 0), marker2}));
}

TEST_F(Vcan, ReceiveTimestampsLieBetweenSendAndReceive) {
  RawSocket a("vcan0"), b("vcan0"), c("vcan0"), d("vcan0");
  b.set(SOL_SOCKET, SO_TIMESTAMP, 1);
  c.set(SOL_SOCKET, SO_TIMESTAMPNS, 1);
  d.set(SOL_SOCKET, SO_TIMESTAMPING,
        static_cast<int>(SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE));

  // The first socket asking for stamps turns receive stamping on through deferred work
  // (net_enable_timestamp); until then a frame carries no stamp, so wait for one that does.
  bool stamping = false;
  for (int i = 0; i < 100 && !stamping; ++i) {
    a.send(make_frame(0x7F0, {}));
    auto rb = b.recv(), rc = c.recv(), rd = d.recv();
    ASSERT_TRUE(rb && rc && rd);
    stamping = rd->ts_software.has_value();
    if (!stamping) ::usleep(10000);
  }
  ASSERT_TRUE(stamping) << "receive stamping never came on";

  int64_t last_b = 0, last_c = 0, last_d = 0;
  for (uint8_t i = 0; i < 10; ++i) {
    const int64_t before = ns(realtime_now());
    a.send(make_frame(0x100 + i, {i}));
    auto rb = b.recv(), rc = c.recv(), rd = d.recv();
    const int64_t after = ns(realtime_now());
    ASSERT_TRUE(rb && rc && rd);
    ASSERT_TRUE(rb->tv) << "SO_TIMESTAMP gives SCM_TIMESTAMP";
    ASSERT_TRUE(rc->ts) << "SO_TIMESTAMPNS gives SCM_TIMESTAMPNS";
    ASSERT_TRUE(rd->ts_software) << "SO_TIMESTAMPING gives a software receive stamp";
    const int64_t tb = int64_t{rb->tv->tv_sec} * 1000000000 + int64_t{rb->tv->tv_usec} * 1000;
    const int64_t tc = ns(*rc->ts), td = ns(*rd->ts_software);
    EXPECT_GE(tb, before / 1000 * 1000);  // microseconds: compare at that resolution
    EXPECT_LE(tb, after);
    EXPECT_GE(tc, before);
    EXPECT_LE(tc, after);
    EXPECT_GE(td, before);
    EXPECT_LE(td, after);
    // One skb, one stamp: all three sockets see the same instant.
    EXPECT_EQ(tc, td);
    EXPECT_EQ(tb / 1000, tc / 1000);
    EXPECT_GE(tb, last_b);
    EXPECT_GE(tc, last_c);
    EXPECT_GE(td, last_d);
    last_b = tb;
    last_c = tc;
    last_d = td;
  }
}

TEST_F(Vcan, DropCounterCountsEveryOverflow) {
  pin_to_current_cpu();
  if (HasFatalFailure()) return;
  RawSocket a("vcan0"), b("vcan0");
  b.set(SOL_SOCKET, SO_RCVBUF, 0);  // the kernel's minimum: a handful of frames
  b.set(SOL_SOCKET, SO_RXQ_OVFL, 1);
  b.set_filters({{0x321, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG},
                 {0x322, CAN_SFF_MASK | CAN_EFF_FLAG | CAN_RTR_FLAG}});

  // 200 frames without reading: the backlog (netdev_max_backlog, 1000) holds them all, so every
  // loss is at b's full receive queue, which is exactly what SO_RXQ_OVFL counts.
  constexpr uint32_t kFlood = 200;
  uint32_t sent = 0, received = 0, drops = 0, last_seq = 0;
  bool any_seq = false;
  for (uint32_t i = 0; i < kFlood; ++i) {
    can_frame f = make_frame(0x321, {0, 0, 0, 0});
    std::memcpy(f.data, &i, sizeof i);
    a.send(f);
    ++sent;
  }
  // Then markers until one arrives: the backlog is FIFO on this CPU, so when a marker is read
  // every earlier frame was either queued (and read) or dropped and counted.
  bool marker_seen = false;
  for (uint32_t m = 0; m < 20 && !marker_seen; ++m) {
    a.send(make_frame(0x322, {static_cast<uint8_t>(m)}));
    ++sent;
    while (auto r = b.recv(500)) {
      ++received;
      EXPECT_GE(r->drops, drops) << "the counter never goes back";
      drops = r->drops;
      if (r->frame.can_id == 0x322) {
        marker_seen = true;
        break;
      }
      uint32_t seq;
      std::memcpy(&seq, r->frame.data, sizeof seq);
      if (any_seq) {
        EXPECT_GT(seq, last_seq) << "frames arrive in order";
      }
      last_seq = seq;
      any_seq = true;
    }
  }
  ASSERT_TRUE(marker_seen);
  EXPECT_GT(drops, 0u) << "a minimal receive buffer overflows under a 200-frame burst";
  EXPECT_EQ(drops, sent - received) << "sent " << sent << ", received " << received;
}

TEST_F(Vcan, ErrorFramesReachOnlySocketsThatAskForThem) {
  RawSocket a("vcan0"), ctrl_busoff("vcan0"), busoff("vcan0"), none("vcan0");
  const can_err_mask_t want = CAN_ERR_CRTL | CAN_ERR_BUSOFF;
  ctrl_busoff.set(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, want);
  busoff.set(SOL_CAN_RAW, CAN_RAW_ERR_FILTER, can_err_mask_t{CAN_ERR_BUSOFF});
  can_err_mask_t got = 0;
  socklen_t len = sizeof got;
  ASSERT_EQ(::getsockopt(ctrl_busoff.fd(), SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &got, &len), 0);
  EXPECT_EQ(got, want);

  // vcan never raises bus errors itself; a raw socket may send an error-class frame, and the
  // CAN core delivers it through the error filters exactly as a controller's would be.
  can_frame passive = make_frame(CAN_ERR_FLAG | CAN_ERR_CRTL, {0, 0, 0, 0, 0, 0, 0, 0});
  passive.len = CAN_ERR_DLC;
  passive.data[1] = CAN_ERR_CRTL_RX_PASSIVE;
  can_frame off = make_frame(CAN_ERR_FLAG | CAN_ERR_BUSOFF, {0, 0, 0, 0, 0, 0, 0, 0});
  a.send(passive);
  a.send(off);
  a.send(make_frame(0x7FF, {}));

  auto r = ctrl_busoff.recv();
  ASSERT_TRUE(r);
  EXPECT_EQ(r->frame.can_id, CAN_ERR_FLAG | CAN_ERR_CRTL);
  EXPECT_EQ(r->frame.data[1], CAN_ERR_CRTL_RX_PASSIVE);
  EXPECT_EQ(ids_until(ctrl_busoff, 0x7FF),
            (std::vector<canid_t>{CAN_ERR_FLAG | CAN_ERR_BUSOFF, 0x7FF}));
  EXPECT_EQ(ids_until(busoff, 0x7FF), (std::vector<canid_t>{CAN_ERR_FLAG | CAN_ERR_BUSOFF, 0x7FF}));
  EXPECT_EQ(ids_until(none, 0x7FF), (std::vector<canid_t>{0x7FF})) << "error frames are opt-in";
}

// Every field of every kind, from the layout tables.
struct FieldRange {
  bool full32;  // an unsigned 32-bit field is a bit pattern: every value is valid
  long long lo, hi;
};
std::vector<std::vector<FieldRange>> field_ranges() {
  std::vector<std::vector<FieldRange>> v(PA_K_COUNT);
#define PA_X_RANGE(k, name, s, w, g, lo, hi, sc, u, doc) \
  v[PA_K_##k].push_back(                                 \
      FieldRange{(w) >= 32 && !(g), static_cast<long long>(lo), static_cast<long long>(hi)});
  PA_FIELDS(PA_X_RANGE)
#undef PA_X_RANGE
  return v;
}

TEST_F(Vcan, EveryKindSurvivesTheRealSocket) {
  RawSocket a("vcan0"), b("vcan0");
  const auto ranges = field_ranges();
  std::mt19937 rng(20240611);
  std::set<uint8_t> kinds_seen;
  int frames = 0;

  for (uint8_t kind = 1; kind < PA_K_COUNT; ++kind) {
    const bool term = pa_kind_is_term(kind);
    const bool addressed = !term;
    ASSERT_EQ(ranges[kind].size(), pa_kind_nfields(kind));
    // Values: all lows, all highs, then random in range; terms with and without replace.
    for (int pattern = 0; pattern < 6; ++pattern) {
      pa_msg m{};
      m.kind = kind;
      m.replace = term ? static_cast<uint8_t>(pattern & 1) : 0;
      m.node = addressed ? static_cast<uint8_t>(pattern == 0 ? 0 : 1 + rng() % PA_NODE_MAX) : 0;
      for (size_t i = 0; i < ranges[kind].size(); ++i) {
        const FieldRange& r = ranges[kind][i];
        if (r.full32) {
          m.f[i] = static_cast<int32_t>(pattern == 0 ? 0u : pattern == 1 ? 0xFFFFFFFFu : rng());
        } else {
          std::uniform_int_distribution<long long> pick(r.lo, r.hi);
          m.f[i] = static_cast<int32_t>(pattern == 0 ? r.lo : pattern == 1 ? r.hi : pick(rng));
        }
      }
      pa_frame out{};
      ASSERT_EQ(pa_encode(&m, &out, nullptr), PA_OK) << pa_kind_name(kind);
      a.send(to_can(out));
      auto got = b.recv();
      ASSERT_TRUE(got) << pa_kind_name(kind) << " frame lost";
      EXPECT_EQ(got->frame.can_id, out.id);
      EXPECT_EQ(got->frame.len, out.dlc);
      EXPECT_EQ(std::memcmp(got->frame.data, out.data, out.dlc), 0);
      pa_msg back{};
      const pa_frame in = to_pa(got->frame);
      ASSERT_EQ(pa_decode(&in, &back), PA_OK) << pa_kind_name(kind);
      EXPECT_EQ(back.kind, kind);
      EXPECT_EQ(back.replace, m.replace);
      if (addressed) {
        EXPECT_EQ(back.node, m.node) << pa_kind_name(kind);
      }
      for (size_t i = 0; i < ranges[kind].size(); ++i) {
        EXPECT_EQ(back.f[i], m.f[i]) << pa_kind_name(kind) << " field " << i;
      }
      kinds_seen.insert(back.kind);
      ++frames;
    }
  }
  EXPECT_EQ(kinds_seen.size(), static_cast<size_t>(PA_K_COUNT - 1));
  int terms = 0;
  for (uint8_t k : kinds_seen) terms += pa_kind_is_term(k);
  EXPECT_EQ(terms, PA_K_T_WAVE - PA_K_T_DCT1D + 1) << "every term form went over the wire";
  EXPECT_EQ(frames, 6 * (PA_K_COUNT - 1));

  // Frames the codec must reject arrive intact too, and decode to the defined rejection.
  struct Bad {
    can_frame f;
    int status;
  };
  const std::vector<Bad> bad = {
      {make_frame(PA_ID(PA_FC_TERM, 7), {0, 0, 0, 0, 0, 0, 0, 0}), PA_ERR_ID},  // no form 7
      {make_frame(PA_ID(PA_FC_TERM, 1), {0, 0, 0, 0, 0, 0, 0}), PA_ERR_DLC},    // 7 bytes
      {make_frame(PA_ID(PA_FC_TERM, 2), {0, 0, 0, 0, 0, 0x10, 0, 0}), PA_ERR_RESERVED},
      {make_frame(PA_ID(PA_FC_CONTROL, 0), {99, 0, 0, 0, 0, 0, 0, 0}), PA_ERR_OPCODE}};
  for (const Bad& x : bad) {
    a.send(x.f);
    auto got = b.recv();
    ASSERT_TRUE(got);
    pa_msg back{};
    const pa_frame in = to_pa(got->frame);
    EXPECT_EQ(pa_decode(&in, &back), x.status) << std::hex << x.f.can_id;
    EXPECT_EQ(back.kind, PA_K_NONE);
  }
}

TEST(VcanMultiBus, BusesAreSeparateAndAnyBindingTellsThemApart) {
  const std::string why = can_unavailable({"vcan0", "vcan1"});
  if (!why.empty()) {
    GTEST_SKIP() << why;
  }
  RawSocket a0("vcan0"), a1("vcan1"), b1("vcan1"), any(nullptr);
  const int if0 = static_cast<int>(::if_nametoindex("vcan0"));
  const int if1 = static_cast<int>(::if_nametoindex("vcan1"));
  ASSERT_NE(if0, if1);

  a0.send(make_frame(0x101, {0xA0}));
  a1.send(make_frame(0x102, {0xA1}));
  a1.send(make_frame(0x103, {}));
  EXPECT_EQ(ids_until(b1, 0x103), (std::vector<canid_t>{0x102, 0x103}))
      << "vcan1 does not see vcan0's frame";

  int seen0 = 0, seen1 = 0;
  for (int i = 0; i < 3; ++i) {
    auto r = any.recv();
    ASSERT_TRUE(r);
    if (r->frame.can_id == 0x101) {
      EXPECT_EQ(r->ifindex, if0);
      ++seen0;
    } else {
      EXPECT_EQ(r->ifindex, if1) << std::hex << r->frame.can_id;
      ++seen1;
    }
  }
  EXPECT_EQ(seen0, 1);
  EXPECT_EQ(seen1, 2);
}

// LCM's default UDP multicast (ttl=0) on this machine: the daemon tests publish plans and read
// status over it, in the VM too (where run.sh routes 224.0.0.0/4 to loopback).
class Echo {
 public:
  void on(const lcm::ReceiveBuffer* rbuf, const std::string& channel) {
    channel_ = channel;
    data_.assign(static_cast<const uint8_t*>(rbuf->data),
                 static_cast<const uint8_t*>(rbuf->data) + rbuf->data_size);
  }
  std::string channel_;
  std::vector<uint8_t> data_;
};

TEST(VmEnvironment, LcmMulticastReachesItself) {
  lcm::LCM lc;
  ASSERT_TRUE(lc.good()) << "LCM could not start (no multicast route on loopback?)";
  Echo echo;
  const std::string channel = "PINARRAY_VCAN_SMOKE_" + std::to_string(::getpid());
  lc.subscribe(channel, &Echo::on, &echo);
  const std::vector<uint8_t> payload = {1, 2, 3, 250};
  for (int attempt = 0; attempt < 10 && echo.data_.empty(); ++attempt) {
    ASSERT_EQ(lc.publish(channel, payload.data(), static_cast<unsigned>(payload.size())), 0);
    lc.handleTimeout(1000);
  }
  EXPECT_EQ(echo.channel_, channel);
  EXPECT_EQ(echo.data_, payload);
}

}  // namespace
