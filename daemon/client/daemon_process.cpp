// DaemonProcess: posix_spawnp a pinarrayd, SIGTERM it, and collect its exit status.
#include "pinarray/daemon_process.hpp"

#include <signal.h>    // kill, SIGTERM, SIGKILL
#include <spawn.h>     // posix_spawnp
#include <sys/wait.h>  // waitpid, WIFEXITED
#include <unistd.h>    // access
#include <time.h>      // nanosleep

#include <cstring>    // std::strerror
#include <stdexcept>  // std::runtime_error

extern char** environ;  // the child inherits LCM_DEFAULT_URL and the like

namespace pinarray {

std::string default_pinarrayd() {
#ifdef PINARRAY_PINARRAYD_BUILD
  if (access(PINARRAY_PINARRAYD_BUILD, X_OK) == 0) return PINARRAY_PINARRAYD_BUILD;
#endif
  return "pinarrayd";
}

DaemonProcess::DaemonProcess(const std::string& binary, const std::vector<std::string>& args) {
  std::vector<std::string> all{binary};
  all.insert(all.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (std::string& a : all) argv.push_back(a.data());
  argv.push_back(nullptr);
  const int e = posix_spawnp(&pid_, binary.c_str(), nullptr, nullptr, argv.data(), environ);
  if (e != 0) {
    pid_ = -1;
    throw std::runtime_error("cannot start " + binary + ": " + std::strerror(e));
  }
}

DaemonProcess::~DaemonProcess() {
  stop();
}

bool DaemonProcess::reap(bool block) {
  if (pid_ <= 0) return true;
  int st = 0;
  const pid_t r = waitpid(pid_, &st, block ? 0 : WNOHANG);
  if (r != pid_) return false;
  rc_ = WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  pid_ = -1;
  return true;
}

bool DaemonProcess::alive() {
  return !reap(false);
}

int DaemonProcess::stop(int timeout_ms) {
  if (pid_ <= 0) return rc_;
  kill(pid_, SIGTERM);
  const timespec tick{0, 10000000};  // 10 ms
  for (int waited = 0; waited < timeout_ms; waited += 10) {
    if (reap(false)) return rc_;
    nanosleep(&tick, nullptr);
  }
  kill(pid_, SIGKILL);  // ours, and it did not stop: the exit code will say so
  reap(true);
  return rc_;
}

}  // namespace pinarray
