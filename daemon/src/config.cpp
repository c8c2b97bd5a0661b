// Configuration loading: toml++ for the file, CLI11 for options that override it.
#include "config.hpp"

#include <CLI/CLI.hpp>    // CLI::App, CLI11_PARSE
#include <toml++/toml.h>  // toml::parse_file, toml::table

#include <cmath>     // std::isfinite
#include <cstdio>    // std::fprintf
#include <optional>  // std::optional
#include <set>       // std::set

namespace pinarrayd {

namespace {

std::string unknown_keys(const toml::table& t, const std::set<std::string>& known,
                         const std::string& where) {
  for (const auto& kv : t) {
    const std::string k(kv.first.str());
    if (!known.count(k)) return "unknown key '" + where + k + "'";
  }
  return "";
}

template <typename T>
bool get(const toml::table& t, const char* key, T* out, std::string* err,
         const std::string& where) {
  const toml::node* n = t.get(key);
  if (!n) return true;
  if constexpr (std::is_same_v<T, std::string>) {
    if (auto v = n->value<std::string>()) {
      *out = *v;
      return true;
    }
  } else if constexpr (std::is_same_v<T, bool>) {
    if (auto v = n->value<bool>()) {
      *out = *v;
      return true;
    }
  } else if constexpr (std::is_floating_point_v<T>) {
    if (auto v = n->value<double>()) {  // integers convert too
      *out = *v;
      return true;
    }
  } else {
    if (n->is_integer()) {
      *out = static_cast<T>(*n->value<int64_t>());
      return true;
    }
  }
  *err = "key '" + where + key + "' has the wrong type";
  return false;
}

// A window of the array on this bus (array.first_module / --first-module and module_count).
std::string set_window(Config* cfg, int first, int count) {
  const int rows = cfg->layout.rows, cols = cfg->layout.cols;
  if (count < 1 || count > 127) return "module_count must be 1..127 (the node ids of one bus)";
  if (first < 1 || first - 1 + count > rows * cols) {
    return "first_module " + std::to_string(first) + " with module_count " + std::to_string(count) +
           " is not inside the " + std::to_string(rows) + "x" + std::to_string(cols) +
           " array's modules 1.." + std::to_string(rows * cols);
  }
  cfg->layout = Layout::window(rows, cols, first, count);
  return "";
}

}  // namespace

std::string load_config_file(const std::string& path, Config* cfg) {
  toml::table root;
  try {
    root = toml::parse_file(path);
  } catch (const toml::parse_error& e) {
    std::string msg = path + ": " + std::string(e.description());
    const auto& src = e.source();
    msg += " (line " + std::to_string(src.begin.line) + ", column " +
           std::to_string(src.begin.column) + ")";
    return msg;
  }
  std::string err = unknown_keys(root, {"bus", "scheduler", "array", "lcm", "sim"}, "");
  if (!err.empty()) return path + ": " + err;
  bool rows_set = false;
  if (const toml::table* t = root["bus"].as_table()) {
    if (!(err = unknown_keys(*t, {"type", "interface", "bitrate", "sndbuf"}, "bus.")).empty())
      return path + ": " + err;
    if (!get(*t, "type", &cfg->bus, &err, "bus.") ||
        !get(*t, "interface", &cfg->interface, &err, "bus.") ||
        !get(*t, "bitrate", &cfg->bitrate, &err, "bus.") ||
        !get(*t, "sndbuf", &cfg->sndbuf, &err, "bus.")) {
      return path + ": " + err;
    }
  }
  if (const toml::table* t = root["scheduler"].as_table()) {
    if (!(err = unknown_keys(*t,
                             {"t_msg", "mode", "realtime", "rt_priority", "hold_on_exit",
                              "send_geometry", "stream_timeout", "plan_inline_bytes"},
                             "scheduler."))
             .empty()) {
      return path + ": " + err;
    }
    if (!get(*t, "t_msg", &cfg->t_msg_s, &err, "scheduler.") ||
        !get(*t, "mode", &cfg->mode, &err, "scheduler.") ||
        !get(*t, "realtime", &cfg->realtime, &err, "scheduler.") ||
        !get(*t, "rt_priority", &cfg->rt_priority, &err, "scheduler.") ||
        !get(*t, "hold_on_exit", &cfg->hold_on_exit, &err, "scheduler.") ||
        !get(*t, "send_geometry", &cfg->send_geometry, &err, "scheduler.") ||
        !get(*t, "stream_timeout", &cfg->stream_timeout_s, &err, "scheduler.") ||
        !get(*t, "plan_inline_bytes", &cfg->plan_inline_bytes, &err, "scheduler.")) {
      return path + ": " + err;
    }
  }
  if (const toml::table* t = root["array"].as_table()) {
    if (!(err = unknown_keys(
              *t, {"rows", "cols", "level", "modules", "first_module", "module_count"}, "array."))
             .empty())
      return path + ": " + err;
    int rows = cfg->layout.rows, cols = cfg->layout.cols;
    if (!get(*t, "rows", &rows, &err, "array.") || !get(*t, "cols", &cols, &err, "array.") ||
        !get(*t, "level", &cfg->level, &err, "array.")) {
      return path + ": " + err;
    }
    rows_set = true;
    cfg->layout = Layout::raster(rows, cols);
    if (const toml::node* mods = t->get("modules")) {
      const toml::array* arr = mods->as_array();
      if (!arr) return path + ": array.modules must be an array of {node, x, y} tables";
      cfg->layout.modules.clear();
      for (const toml::node& e : *arr) {
        const toml::table* m = e.as_table();
        if (!m) return path + ": array.modules entries must be {node = .., x = .., y = ..}";
        if (!(err = unknown_keys(*m, {"node", "x", "y"}, "array.modules.")).empty())
          return path + ": " + err;
        int64_t node = -1, x = -1, y = -1;
        if (!get(*m, "node", &node, &err, "array.modules.") ||
            !get(*m, "x", &x, &err, "array.modules.") ||
            !get(*m, "y", &y, &err, "array.modules.")) {
          return path + ": " + err;
        }
        if (node < 1 || node > 127 || x < 0 || x > 255 || y < 0 || y > 255) {
          return path + ": array.modules entry node " + std::to_string(node) + " (" +
                 std::to_string(x) + ", " + std::to_string(y) + ") out of range";
        }
        cfg->layout.modules.push_back(ModulePlace{
            static_cast<uint8_t>(node), static_cast<uint8_t>(x), static_cast<uint8_t>(y)});
      }
    }
    int first = 0, count = 0;
    if (!get(*t, "first_module", &first, &err, "array.") ||
        !get(*t, "module_count", &count, &err, "array.")) {
      return path + ": " + err;
    }
    if (first != 0 || count != 0) {
      if (t->get("modules")) return path + ": give array.modules or first_module/module_count";
      err = set_window(cfg, first, count);
      if (!err.empty()) return path + ": " + err;
    }
  }
  (void)rows_set;
  if (const toml::table* t = root["lcm"].as_table()) {
    if (!(err = unknown_keys(
              *t, {"url", "prefix", "status_hz", "array_hz", "plan_channel", "command_channel"},
              "lcm."))
             .empty())
      return path + ": " + err;
    if (!get(*t, "url", &cfg->lcm_url, &err, "lcm.") ||
        !get(*t, "plan_channel", &cfg->plan_channel, &err, "lcm.") ||
        !get(*t, "command_channel", &cfg->command_channel, &err, "lcm.") ||
        !get(*t, "prefix", &cfg->prefix, &err, "lcm.") ||
        !get(*t, "status_hz", &cfg->status_hz, &err, "lcm.") ||
        !get(*t, "array_hz", &cfg->array_hz, &err, "lcm.")) {
      return path + ": " + err;
    }
  }
  if (const toml::table* t = root["sim"].as_table()) {
    if (!(err = unknown_keys(*t, {"txqueuelen", "tau", "heartbeat"}, "sim.")).empty())
      return path + ": " + err;
    if (!get(*t, "txqueuelen", &cfg->sim_txqueuelen, &err, "sim.") ||
        !get(*t, "tau", &cfg->sim_tau_s, &err, "sim.") ||
        !get(*t, "heartbeat", &cfg->sim_heartbeat, &err, "sim.")) {
      return path + ": " + err;
    }
  }
  return "";
}

std::string finish_config(Config* cfg) {
  if (cfg->bus.empty()) cfg->bus = cfg->interface.empty() ? "sim" : "socketcan";
  if (cfg->bus != "sim" && cfg->bus != "socketcan")
    return "bus must be sim or socketcan, not '" + cfg->bus + "'";
  if (cfg->bus == "socketcan" && cfg->interface.empty()) return "--bus socketcan needs --interface";
  if (cfg->bitrate < 10000 || cfg->bitrate > 1000000) return "bitrate must be 10000..1000000 bit/s";
  if (!std::isfinite(cfg->t_msg_s) || cfg->t_msg_s < 0.0002 || cfg->t_msg_s > 0.1) {
    return "t_msg must be 0.0002..0.1 s";
  }
  if (cfg->mode != "periodic" && cfg->mode != "bus-limited")
    return "mode must be periodic or bus-limited";
  if (!std::isfinite(cfg->stream_timeout_s) || cfg->stream_timeout_s < 0.001 ||
      cfg->stream_timeout_s > 60.0)
    return "stream_timeout must be 0.001..60 s";
  if (cfg->rt_priority < 1 || cfg->rt_priority > 99) return "rt_priority must be 1..99";
  if (cfg->plan_inline_bytes < 0 || cfg->plan_inline_bytes > 1 << 20)
    return "plan_inline_bytes must be 0..1048576";
  if (!std::isfinite(cfg->level) || cfg->level < 0 || cfg->level > 65535.0 / 65536.0)
    return "level must be 0..1 stroke";
  if (cfg->prefix.size() > 64) return "prefix longer than 64 characters";
  if (cfg->plan_channel.size() > 63 || cfg->command_channel.size() > 63)
    return "plan_channel and command_channel: at most 63 characters (LCM's limit)";
  if (!(cfg->status_hz > 0 && cfg->status_hz <= 1000) ||
      !(cfg->array_hz >= 0 && cfg->array_hz <= 1000)) {
    return "status_hz must be in (0, 1000], array_hz in [0, 1000]";
  }
  if (cfg->sim_txqueuelen < 1 || cfg->sim_txqueuelen > 100000)
    return "sim.txqueuelen must be 1..100000";
  if (!(cfg->sim_tau_s >= 0 && cfg->sim_tau_s <= 100)) return "sim.tau must be 0..100 s";
  std::string e = cfg->layout.check();
  if (!e.empty()) return "array: " + e;
  return "";
}

int parse_command_line(int argc, char** argv, Config* cfg) {
  CLI::App app{"pinarrayd: owns the CAN bus of a pin array; sends planned frames every T_msg"};
  std::string config_path;
  std::optional<std::string> bus, iface, url, prefix, mode;
  std::optional<double> t_msg, status_hz, array_hz, stream_timeout;
  std::optional<int64_t> bitrate;
  std::optional<int> rows, cols, first_module, module_count;
  std::optional<std::string> plan_channel, command_channel;
  bool no_rt = false, hold = false, verbose = false, hooks = false, no_geom = false;
  app.add_option("--config,-c", config_path, "TOML configuration file")->check(CLI::ExistingFile);
  app.add_option("--bus", bus,
                 "sim | socketcan (default: socketcan if an interface is set, else sim)");
  app.add_option("--interface,-i", iface, "SocketCAN interface (can0, vcan0, ...)");
  app.add_option("--bitrate", bitrate, "bus bitrate in bit/s (frame durations on the sim bus)");
  app.add_option("--t-msg", t_msg, "frame period in seconds (0.0002..0.1, default 0.005)");
  app.add_option("--mode", mode, "periodic | bus-limited");
  app.add_option("--stream-timeout", stream_timeout,
                 "seconds to wait for a streamed plan's next part before closing it "
                 "(0.001..60, default 0.5)");
  app.add_option("--rows", rows, "array rows (raster layout)");
  app.add_option("--cols", cols, "array columns (raster layout)");
  app.add_option("--first-module", first_module,
                 "this bus holds modules first..first+count-1 of the array (1 + y * cols + x), "
                 "as nodes 1..count");
  app.add_option("--module-count", module_count, "modules on this bus (with --first-module)");
  app.add_option("--plan-channel", plan_channel,
                 "LCM channel of plans (default <prefix>PLAN; daemons of one array share it)");
  app.add_option("--command-channel", command_channel,
                 "LCM channel of commands (default <prefix>COMMAND)");
  app.add_option("--lcm-url", url, "LCM URL (default: LCM's own default, honours LCM_DEFAULT_URL)");
  app.add_option("--prefix", prefix, "LCM channel prefix (default PINARRAY_)");
  app.add_option("--status-hz", status_hz, "status_t rate (default 10)");
  app.add_option("--array-hz", array_hz, "array_state_t rate of the sim bus, 0 = off (default 30)");
  app.add_flag("--no-realtime", no_rt, "do not ask for SCHED_FIFO / mlockall");
  app.add_flag("--hold-on-exit", hold, "broadcast CONTROL HOLD before exiting");
  app.add_flag("--no-geometry", no_geom, "do not send CFG_GEOMETRY to every module at startup");
  app.add_flag("--verbose,-v", verbose, "one status line on stderr every second");
  app.add_flag("--test-hooks", hooks,
               "tests only: SIGUSR1 stalls the sending thread, SIGUSR2 resumes");
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  if (!config_path.empty()) {
    const std::string err = load_config_file(config_path, cfg);
    if (!err.empty()) {
      std::fprintf(stderr, "pinarrayd: %s\n", err.c_str());
      return 2;
    }
  }
  if (bus) cfg->bus = *bus;
  if (iface) cfg->interface = *iface;
  if (bitrate) cfg->bitrate = *bitrate;
  if (t_msg) cfg->t_msg_s = *t_msg;
  if (mode) cfg->mode = *mode;
  if (stream_timeout) cfg->stream_timeout_s = *stream_timeout;
  if (url) cfg->lcm_url = *url;
  if (prefix) cfg->prefix = *prefix;
  if (status_hz) cfg->status_hz = *status_hz;
  if (array_hz) cfg->array_hz = *array_hz;
  if (rows || cols) {
    const int r = rows ? *rows : cfg->layout.rows;
    const int c = cols ? *cols : cfg->layout.cols;
    cfg->layout = Layout::raster(r, c);
  }
  if (first_module || module_count) {
    const std::string err = set_window(cfg, first_module.value_or(1),
                                       module_count.value_or(cfg->layout.rows * cfg->layout.cols));
    if (!err.empty()) {
      std::fprintf(stderr, "pinarrayd: %s\n", err.c_str());
      return 2;
    }
  }
  if (plan_channel) cfg->plan_channel = *plan_channel;
  if (command_channel) cfg->command_channel = *command_channel;
  if (no_rt) cfg->realtime = false;
  if (hold) cfg->hold_on_exit = true;
  if (no_geom) cfg->send_geometry = false;
  if (verbose) cfg->verbose = true;
  if (hooks) cfg->test_hooks = true;
  const std::string err = finish_config(cfg);
  if (!err.empty()) {
    std::fprintf(stderr, "pinarrayd: %s\n", err.c_str());
    return 2;
  }
  return -1;
}

}  // namespace pinarrayd
