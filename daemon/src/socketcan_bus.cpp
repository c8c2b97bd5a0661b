// SocketCAN implementation of the bus interface (Linux AF_CAN, CAN_RAW).
#include "socketcan_bus.hpp"

#include <errno.h>             // errno, ENOBUFS, ENETDOWN
#include <fcntl.h>             // fcntl, O_NONBLOCK
#include <linux/can.h>         // can_frame, sockaddr_can, CAN_SFF_MASK
#include <linux/can/error.h>   // CAN_ERR_* bits
#include <linux/can/raw.h>     // CAN_RAW_FILTER, CAN_RAW_ERR_FILTER
#include <linux/net_tstamp.h>  // SOF_TIMESTAMPING_*
#include <net/if.h>            // if_nametoindex, ifreq, IFF_UP
#include <poll.h>              // poll, POLLOUT, POLLIN
#include <sys/ioctl.h>         // ioctl, SIOCGIFFLAGS
#include <sys/socket.h>        // socket, setsockopt, recvmsg
#include <time.h>              // timespec, nanosleep
#include <unistd.h>            // close, write

#include <cstring>  // std::memcpy, std::strerror

namespace pinarrayd {

namespace {
// Module -> host function codes: FEEDBACK (5), IDENT (6), STATS (13), HEARTBEAT (14).
constexpr canid_t kFcMask = 0x780u | CAN_EFF_FLAG | CAN_RTR_FLAG;
}  // namespace

SocketCanBus::SocketCanBus(std::string ifname, int64_t bitrate, int sndbuf)
    : ifname_(std::move(ifname)), bitrate_(bitrate), sndbuf_(sndbuf) {}

SocketCanBus::~SocketCanBus() {
  if (tx_fd_ >= 0) close(tx_fd_);
  if (rx_fd_ >= 0) close(rx_fd_);
}

bool SocketCanBus::af_can_available() {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) return false;
  close(fd);
  return true;
}

bool SocketCanBus::interface_up() const {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) return false;
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, ifname_.c_str(), IFNAMSIZ - 1);
  const bool up = ioctl(fd, SIOCGIFFLAGS, &ifr) == 0 && (ifr.ifr_flags & IFF_UP);
  close(fd);
  return up;
}

int SocketCanBus::open_socket(bool rx, std::string* err) {
  const int fd = socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) {
    *err = std::string("socket(PF_CAN): ") + std::strerror(errno);
    return -1;
  }
  const unsigned idx = if_nametoindex(ifname_.c_str());
  if (idx == 0) {
    *err = "no CAN interface " + ifname_;
    close(fd);
    return -1;
  }
  if (rx) {
    const can_filter filters[] = {{PA_ID(PA_FC_FEEDBACK, 0), kFcMask},
                                  {PA_ID(PA_FC_IDENT, 0), kFcMask},
                                  {PA_ID(PA_FC_STATS, 0), kFcMask},
                                  {PA_ID(PA_FC_HEARTBEAT, 0), kFcMask}};
    setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, filters, sizeof(filters));
    const can_err_mask_t em = CAN_ERR_TX_TIMEOUT | CAN_ERR_LOSTARB | CAN_ERR_CRTL | CAN_ERR_PROT |
                              CAN_ERR_TRX | CAN_ERR_ACK | CAN_ERR_BUSOFF | CAN_ERR_BUSERROR |
                              CAN_ERR_RESTARTED | CAN_ERR_CNT;
    setsockopt(fd, SOL_CAN_RAW, CAN_RAW_ERR_FILTER, &em, sizeof(em));
    const int ts = SOF_TIMESTAMPING_RX_SOFTWARE | SOF_TIMESTAMPING_SOFTWARE;
    setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPING, &ts, sizeof(ts));
    const int one = 1;
    setsockopt(fd, SOL_SOCKET, SO_RXQ_OVFL, &one, sizeof(one));
  } else {
    // The sending socket receives nothing at all.
    setsockopt(fd, SOL_CAN_RAW, CAN_RAW_FILTER, nullptr, 0);
    // A small send buffer makes the socket itself block (EAGAIN, POLLOUT) before the qdisc
    // overflows with ENOBUFS, for which poll() gives no wakeup.
    const int sb = sndbuf_;
    setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &sb, sizeof(sb));
  }
  fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = static_cast<int>(idx);
  if (bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) != 0) {
    *err = "bind(" + ifname_ + "): " + std::strerror(errno);
    close(fd);
    return -1;
  }
  return fd;
}

std::string SocketCanBus::open() {
  std::string err;
  std::lock_guard<std::mutex> tl(tx_mu_);
  std::lock_guard<std::mutex> rl(rx_mu_);
  const int tx = open_socket(false, &err);
  if (tx < 0) return err;
  const int rx = open_socket(true, &err);
  if (rx < 0) {
    close(tx);
    return err;
  }
  if (tx_fd_ >= 0) close(tx_fd_);
  if (rx_fd_ >= 0) close(rx_fd_);
  tx_fd_ = tx;
  rx_fd_ = rx;
  last_ovfl_ = 0;
  rx_down_ = false;
  state_ = static_cast<int>(interface_up() ? BusState::Ok : BusState::Down);
  return "";
}

SendResult SocketCanBus::try_send(const pa_frame& f) {
  std::lock_guard<std::mutex> tl(tx_mu_);
  if (tx_fd_ < 0) return SendResult::Down;
  can_frame cf{};
  cf.can_id = f.id & CAN_SFF_MASK;
  cf.can_dlc = f.dlc;
  std::memcpy(cf.data, f.data, 8);
  const ssize_t n = write(tx_fd_, &cf, sizeof(cf));
  if (n == static_cast<ssize_t>(sizeof(cf))) {
    std::lock_guard<std::mutex> cl(counters_mu_);
    ++counters_.tx_frames;
    return SendResult::Ok;
  }
  const int e = errno;
  if (e == ENOBUFS || e == EAGAIN) {
    std::lock_guard<std::mutex> cl(counters_mu_);
    ++counters_.enobufs;
    return SendResult::WouldBlock;
  }
  // ENETDOWN, ENXIO, ENODEV: the interface went down or away.
  state_ = static_cast<int>(BusState::Down);
  return SendResult::Down;
}

bool SocketCanBus::wait_writable(int64_t deadline_ns) {
  int fd;
  {
    std::lock_guard<std::mutex> tl(tx_mu_);
    fd = tx_fd_;
  }
  if (fd < 0 || state() == BusState::Down) return false;
  const int64_t now = mono_ns();
  if (now >= deadline_ns) return false;
  pollfd p{fd, POLLOUT, 0};
  const int ms = static_cast<int>((deadline_ns - now + 999999) / 1000000);
  const int r = poll(&p, 1, ms);
  if (r <= 0) return false;
  if (p.revents & (POLLERR | POLLHUP | POLLNVAL)) {
    if (!interface_up()) state_ = static_cast<int>(BusState::Down);
    return false;
  }
  // POLLOUT also reports "writable" while the qdisc is full (ENOBUFS): give the controller one
  // frame time (worst-case 135 bits) to drain before the resend, instead of spinning.
  const int64_t frame_ns = 135LL * 1000000000LL / bitrate_;
  timespec ts{0, static_cast<long>(frame_ns)};
  nanosleep(&ts, nullptr);
  return true;
}

void SocketCanBus::handle_error_frame(const uint8_t* d, uint32_t id) {
  std::lock_guard<std::mutex> cl(counters_mu_);
  ++counters_.error_frames;
  if (id & CAN_ERR_BUSOFF) {
    state_ = static_cast<int>(BusState::BusOff);
  } else if (id & CAN_ERR_RESTARTED) {
    state_ = static_cast<int>(BusState::Ok);
  } else if (id & CAN_ERR_CRTL) {
    if (d[1] & (CAN_ERR_CRTL_RX_PASSIVE | CAN_ERR_CRTL_TX_PASSIVE)) {
      state_ = static_cast<int>(BusState::ErrorPassive);
    } else if (d[1] & (CAN_ERR_CRTL_RX_WARNING | CAN_ERR_CRTL_TX_WARNING)) {
      state_ = static_cast<int>(BusState::ErrorWarning);
    } else if (d[1] & CAN_ERR_CRTL_ACTIVE) {
      state_ = static_cast<int>(BusState::Ok);
    }
  }
  if (id & CAN_ERR_CNT) {  // controller error counters in data[6] (TX) and data[7] (RX)
    counters_.tx_errors = d[6];
    counters_.rx_errors = d[7];
  }
}

bool SocketCanBus::receive(RxFrame* out, int timeout_ms) {
  std::lock_guard<std::mutex> rl(rx_mu_);
  if (rx_fd_ < 0) return false;
  pollfd p{rx_fd_, POLLIN, 0};
  if (poll(&p, 1, timeout_ms) <= 0) return false;
  can_frame cf{};
  iovec iov{&cf, sizeof(cf)};
  alignas(cmsghdr) char ctrl[CMSG_SPACE(3 * sizeof(timespec)) + CMSG_SPACE(sizeof(uint32_t))];
  msghdr msg{};
  msg.msg_iov = &iov;
  msg.msg_iovlen = 1;
  msg.msg_control = ctrl;
  msg.msg_controllen = sizeof(ctrl);
  const ssize_t n = recvmsg(rx_fd_, &msg, MSG_DONTWAIT);
  if (n < 0) {
    if (errno == ENETDOWN || errno == ENODEV || errno == ENXIO) {
      state_ = static_cast<int>(BusState::Down);
      rx_down_ = true;
    }
    return false;
  }
  if (n != static_cast<ssize_t>(sizeof(cf))) return false;
  out->t_ns = real_ns();
  for (cmsghdr* c = CMSG_FIRSTHDR(&msg); c; c = CMSG_NXTHDR(&msg, c)) {
    if (c->cmsg_level != SOL_SOCKET) continue;
    if (c->cmsg_type == SO_TIMESTAMPING) {
      timespec ts[3];
      std::memcpy(ts, CMSG_DATA(c), sizeof(ts));
      out->t_ns = static_cast<int64_t>(ts[0].tv_sec) * 1000000000LL + ts[0].tv_nsec;
    } else if (c->cmsg_type == SO_RXQ_OVFL) {
      uint32_t ovfl = 0;
      std::memcpy(&ovfl, CMSG_DATA(c), sizeof(ovfl));
      std::lock_guard<std::mutex> cl(counters_mu_);
      counters_.rx_dropped += static_cast<uint32_t>(ovfl - last_ovfl_);  // cumulative per socket
      last_ovfl_ = ovfl;
    }
  }
  out->frame = pa_frame{};
  out->frame.id = static_cast<uint16_t>(cf.can_id & CAN_SFF_MASK);
  out->frame.dlc = cf.can_dlc > 8 ? 8 : cf.can_dlc;
  std::memcpy(out->frame.data, cf.data, 8);
  out->error = (cf.can_id & CAN_ERR_FLAG) != 0;
  if (out->error) {
    handle_error_frame(cf.data, cf.can_id);
  } else {
    std::lock_guard<std::mutex> cl(counters_mu_);
    ++counters_.rx_frames;
  }
  return true;
}

bool SocketCanBus::reopen() {
  // Already reopened by the other thread (sender or receiver) since the interface went down.
  if (state() != BusState::Down) return true;
  if (!interface_up()) {
    state_ = static_cast<int>(BusState::Down);
    return false;
  }
  if (!open().empty()) return false;
  std::lock_guard<std::mutex> cl(counters_mu_);
  ++counters_.reopens;
  return true;
}

bool SocketCanBus::flush(int timeout_ms) {
  // The kernel queue drains on its own; wait until the socket's send buffer is empty.
  const int64_t end = mono_ns() + static_cast<int64_t>(timeout_ms) * 1000000;
  for (;;) {
    int fd, pending = 0;
    {
      std::lock_guard<std::mutex> tl(tx_mu_);
      fd = tx_fd_;
    }
    if (fd < 0 || ioctl(fd, TIOCOUTQ, &pending) != 0 || pending == 0) return true;
    if (mono_ns() > end) return false;
    timespec ts{0, 1000000};
    nanosleep(&ts, nullptr);
  }
}

BusCounters SocketCanBus::counters() const {
  std::lock_guard<std::mutex> cl(counters_mu_);
  return counters_;
}

}  // namespace pinarrayd
