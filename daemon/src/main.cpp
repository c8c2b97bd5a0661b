// pinarrayd: the daemon's entry point (configuration, signals, run loop).
#include <pthread.h>  // pthread_sigmask
#include <signal.h>   // sigwait, SIGTERM, SIGINT, SIGUSR1, SIGUSR2

#include <atomic>  // std::atomic
#include <cstdio>  // std::fprintf
#include <thread>  // std::thread

#include "config.hpp"  // Config, parse_command_line
#include "daemon.hpp"  // Daemon

namespace {
std::atomic<bool> g_stop{false};
std::atomic<int> g_stall{0};
}  // namespace

int main(int argc, char** argv) {
  pinarrayd::Config cfg;
  const int rc = pinarrayd::parse_command_line(argc, argv, &cfg);
  if (rc >= 0) return rc;

  // Every thread started from here inherits the blocked set; one thread takes the signals
  // synchronously, so no handler runs in the middle of a frame hand-off.
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGTERM);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGUSR1);
  sigaddset(&set, SIGUSR2);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
  std::thread sig([set] {
    for (;;) {
      int s = 0;
      if (sigwait(&set, &s) != 0) continue;
      if (s == SIGUSR1) {
        g_stall = 1;
      } else if (s == SIGUSR2) {
        g_stall = 0;
      } else {
        g_stop = true;
        return;
      }
    }
  });
  sig.detach();

  pinarrayd::Daemon d(cfg);
  const std::string err = d.start();
  if (!err.empty()) {
    std::fprintf(stderr, "pinarrayd: %s\n", err.c_str());
    return 1;
  }
  if (cfg.verbose) {
    std::fprintf(stderr, "pinarrayd: bus %s, %dx%d, T_msg %.4f s, %s, LCM '%s' prefix %s\n",
                 d.bus().name().c_str(), cfg.layout.rows, cfg.layout.cols, cfg.t_msg_s,
                 cfg.mode.c_str(), cfg.lcm_url.c_str(), cfg.prefix.c_str());
  }
  d.run(g_stop, &g_stall);
  return 0;
}
