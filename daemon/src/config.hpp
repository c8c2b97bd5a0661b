// Daemon configuration: defaults, the TOML file (toml++) and the command line (CLI11) on top.
#pragma once

#include <cstdint>  // int64_t
#include <string>   // std::string

#include "layout.hpp"  // Layout

namespace pinarrayd {

struct Config {
  std::string bus;        // "sim" | "socketcan"; empty: socketcan if an interface is set, else sim
  std::string interface;  // can0, vcan0, ...
  int64_t bitrate = 500000;
  double t_msg_s = 0.005;
  std::string mode = "periodic";  // periodic | bus-limited
  bool realtime = true;
  int rt_priority = 50;
  bool hold_on_exit = false;
  bool send_geometry = true;
  // A streamed plan (plan_t.more) whose next part does not come within this is closed as if
  // its last part had come (latched: LATCH is sent). A planner publishes a part every ~1 ms.
  double stream_timeout_s = 0.5;
  // Plans up to this many bytes of plan_t (about 30 items) are decoded and validated on the
  // sending thread as they come (~9 us here); longer ones on the plan worker, handed over
  // lock-free, so a big plan never delays the running plan's frames. 0: every plan on the worker.
  int64_t plan_inline_bytes = 1024;
  Layout layout = Layout::raster(4, 4);
  double level = 0.5;   // stroke shown for a zero accumulator
  std::string lcm_url;  // empty: LCM's default (LCM_DEFAULT_URL, else udpm ttl=0)
  std::string prefix = "PINARRAY_";
  double status_hz = 10.0;
  double array_hz = 30.0;
  int sim_txqueuelen = 10;
  double sim_tau_s = 0.05;
  bool sim_heartbeat = true;
  int sndbuf = 0;  // socketcan SO_SNDBUF (0: the kernel's minimum, so POLLOUT means room)
  bool verbose = false;
  bool test_hooks = false;  // SIGUSR1 stalls the sending thread, SIGUSR2 resumes (tests only)

  std::string plan_channel;     // empty: <prefix>PLAN
  std::string command_channel;  // empty: <prefix>COMMAND

  bool sim() const { return bus == "sim"; }
  // Several daemons of one array (one per bus) share the plan and command channels: one plan
  // drives every bus, each daemon sends its own modules' items.
  std::string plan_channel_name() const {
    return plan_channel.empty() ? prefix + "PLAN" : plan_channel;
  }
  std::string command_channel_name() const {
    return command_channel.empty() ? prefix + "COMMAND" : command_channel;
  }
};

// Read a TOML file into cfg; returns an error message, empty on success. Unknown keys are errors.
std::string load_config_file(const std::string& path, Config* cfg);
// Check ranges and resolve defaults (bus type); returns an error message, empty when fine.
std::string finish_config(Config* cfg);
// Parse the command line (loading --config first, then applying options over it).
// Returns -1 to continue, else the exit code (help, version, errors).
int parse_command_line(int argc, char** argv, Config* cfg);

}  // namespace pinarrayd
