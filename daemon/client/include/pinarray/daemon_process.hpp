// A pinarrayd child process (tests, experiments, demo): started with its arguments, stopped with
// SIGTERM, exit status kept.
#pragma once

#include <sys/types.h>  // pid_t

#include <string>  // std::string
#include <vector>  // std::vector

namespace pinarray {

// The pinarrayd of this build tree when it exists, else "pinarrayd" (looked up in PATH).
std::string default_pinarrayd();

class DaemonProcess {
 public:
  // Starts `binary args...` (posix_spawnp); throws std::runtime_error when it cannot start.
  DaemonProcess(const std::string& binary, const std::vector<std::string>& args);
  ~DaemonProcess();  // stop()
  DaemonProcess(const DaemonProcess&) = delete;
  DaemonProcess& operator=(const DaemonProcess&) = delete;

  // SIGTERM and wait; SIGKILL after timeout_ms. The exit code (128 + signal when killed).
  int stop(int timeout_ms = 5000);
  // Still running (false once it has exited, whatever the reason).
  bool alive();
  pid_t pid() const { return pid_; }

 private:
  bool reap(bool block);
  pid_t pid_ = -1;
  int rc_ = -1;
};

}  // namespace pinarray
