// The bus interface the scheduler drives: hand a frame to the bus, receive with timestamps, state.
#pragma once

#include <cstdint>  // int64_t, uint32_t
#include <string>   // std::string

#include "pinarray/protocol.h"  // pa_frame

namespace pinarrayd {

// status_t.BUS_* values.
enum class BusState : int8_t { Ok = 0, ErrorWarning = 1, ErrorPassive = 2, BusOff = 3, Down = 4 };

enum class SendResult {
  Ok,          // the bus (kernel queue or simulated controller) owns the frame now
  WouldBlock,  // transmit queue full (ENOBUFS/EAGAIN): wait_writable() and send the same frame
  Down         // interface down or gone: reopen() and start the current shape again
};

struct RxFrame {
  pa_frame frame;
  int64_t t_ns;  // receive time, CLOCK_REALTIME ns (kernel timestamp where the bus has one)
  bool error;    // an error frame (bus state changes are applied before it is returned)
};

struct BusCounters {
  int64_t tx_frames = 0;   // frames accepted by try_send
  int64_t rx_frames = 0;   // module -> host frames received
  int64_t rx_dropped = 0;  // frames the receive path lost (SO_RXQ_OVFL, full simulated queue)
  int64_t enobufs = 0;     // transmit-queue-full events (the frame was kept and resent)
  int64_t tx_errors = 0;   // controller transmit error counter (or count of TX error frames)
  int64_t rx_errors = 0;   // controller receive error counter
  int64_t error_frames = 0;
  int64_t reopens = 0;
};

class Bus {
 public:
  virtual ~Bus() = default;
  // "sim", "vcan0", ...
  virtual std::string name() const = 0;
  // Hand one frame to the bus without blocking.
  virtual SendResult try_send(const pa_frame& f) = 0;
  // Wait until try_send may succeed, at most until the CLOCK_MONOTONIC time deadline_ns.
  // Returns false on timeout or when the bus is down.
  virtual bool wait_writable(int64_t deadline_ns) = 0;
  // Receive one module -> host frame (or error frame); false after timeout_ms without one.
  virtual bool receive(RxFrame* out, int timeout_ms) = 0;
  // After Down: try once to open the interface again; true when it is usable.
  virtual bool reopen() = 0;
  // Wait until every frame handed over has left the transmit queue (or timeout); for shutdown.
  virtual bool flush(int timeout_ms) = 0;
  virtual BusState state() const = 0;
  virtual BusCounters counters() const = 0;
};

// Send with the ENOBUFS discipline: keep the frame, wait for room, resend; never drop, never
// reorder. Returns Ok, or Down (the frame was not sent), or WouldBlock if deadline_ns passed.
SendResult send_blocking(Bus& bus, const pa_frame& f, int64_t deadline_ns);

// CLOCK_MONOTONIC and CLOCK_REALTIME in ns.
int64_t mono_ns();
int64_t real_ns();
// Sleep until an absolute CLOCK_MONOTONIC time (TIMER_ABSTIME), again after a signal.
void sleep_until_mono(int64_t t_ns);

}  // namespace pinarrayd
