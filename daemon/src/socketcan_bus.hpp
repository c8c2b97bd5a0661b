// SocketCAN bus: raw CAN socket with module->host filters, error frames, kernel RX timestamps,
// RX drop counter, ENOBUFS-safe sending and reopening when the interface goes down and up.
#pragma once

#include <atomic>  // std::atomic
#include <mutex>   // std::mutex
#include <string>  // std::string

#include "bus.hpp"  // Bus

namespace pinarrayd {

class SocketCanBus : public Bus {
 public:
  // Opens nothing yet: open() does, so the caller can report why it failed.
  SocketCanBus(std::string ifname, int64_t bitrate, int sndbuf);
  ~SocketCanBus() override;
  SocketCanBus(const SocketCanBus&) = delete;
  SocketCanBus& operator=(const SocketCanBus&) = delete;

  // Returns an error message, empty on success.
  std::string open();

  std::string name() const override { return ifname_; }
  SendResult try_send(const pa_frame& f) override;
  bool wait_writable(int64_t deadline_ns) override;
  bool receive(RxFrame* out, int timeout_ms) override;
  bool reopen() override;
  bool flush(int timeout_ms) override;
  BusState state() const override { return static_cast<BusState>(state_.load()); }
  BusCounters counters() const override;

  // True when the kernel has AF_CAN at all (tests skip without it).
  static bool af_can_available();

 private:
  int open_socket(bool rx, std::string* err);
  bool interface_up() const;
  void handle_error_frame(const uint8_t* data, uint32_t can_id);

  std::string ifname_;
  int64_t bitrate_;
  int sndbuf_;
  int tx_fd_ = -1;  // sends; receives nothing (empty filter)
  int rx_fd_ = -1;  // module -> host identifiers and error frames
  std::mutex tx_mu_, rx_mu_;
  mutable std::mutex counters_mu_;
  BusCounters counters_;
  uint32_t last_ovfl_ = 0;
  std::atomic<int> state_{static_cast<int>(BusState::Down)};
  std::atomic<bool> rx_down_{false};
};

}  // namespace pinarrayd
