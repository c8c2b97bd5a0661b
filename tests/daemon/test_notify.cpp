// systemd notification: the real pinarrayd under a NOTIFY_SOCKET this test owns sends READY=1,
// then WATCHDOG=1 while its scheduler runs; a stalled sending thread stops the pings.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <signal.h>      // kill, SIGTERM, SIGUSR1
#include <sys/socket.h>  // socket, bind, recv
#include <sys/un.h>      // sockaddr_un
#include <sys/wait.h>    // waitpid
#include <unistd.h>      // fork, execv

#include <chrono>   // std::chrono
#include <cstring>  // std::strncpy
#include <string>   // std::string

namespace {

struct Msg {
  std::string text;
  double t;  // seconds since start
};

class NotifyRig {
 public:
  NotifyRig() {
    path_ = testing::TempDir() + "pinarrayd_notify_" + std::to_string(getpid()) + ".sock";
    unlink(path_.c_str());
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path_.c_str(), sizeof(a.sun_path) - 1);
    EXPECT_EQ(bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)), 0);
    t0_ = std::chrono::steady_clock::now();
  }
  ~NotifyRig() {
    if (pid_ > 0) {
      kill(pid_, SIGKILL);
      waitpid(pid_, nullptr, 0);
    }
    close(fd_);
    unlink(path_.c_str());
  }
  void start() {
    const int port = 20000 + (getpid() * 7) % 40000;
    const std::string url = "udpm://239.255.76.67:" + std::to_string(port) + "?ttl=0";
    pid_ = fork();
    if (pid_ == 0) {
      setenv("NOTIFY_SOCKET", path_.c_str(), 1);
      setenv("WATCHDOG_USEC", "200000", 1);  // 200 ms: pings every ~100 ms
      unsetenv("WATCHDOG_PID");
      const char* argv[] = {PINARRAYD_BIN,  "--bus",     "sim",       "--no-realtime",
                            "--test-hooks", "--lcm-url", url.c_str(), nullptr};
      execv(PINARRAYD_BIN, const_cast<char* const*>(argv));
      _exit(127);
    }
  }
  // Messages that arrive within seconds.
  std::vector<Msg> collect(double seconds) {
    std::vector<Msg> v;
    const auto end = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
    while (std::chrono::steady_clock::now() < end) {
      timeval tv{0, 20000};
      setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
      char buf[4096];
      const ssize_t n = recv(fd_, buf, sizeof(buf) - 1, 0);
      if (n <= 0) continue;
      v.push_back({std::string(buf, static_cast<size_t>(n)), now()});
    }
    return v;
  }
  double now() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0_).count();
  }
  pid_t pid() const { return pid_; }
  int wait_exit() {
    int st = 0;
    waitpid(pid_, &st, 0);
    pid_ = -1;
    return WIFEXITED(st) ? WEXITSTATUS(st) : 128 + WTERMSIG(st);
  }

 private:
  std::string path_;
  int fd_ = -1;
  pid_t pid_ = -1;
  std::chrono::steady_clock::time_point t0_;
};

int count(const std::vector<Msg>& v, const char* what) {
  int n = 0;
  for (const Msg& m : v) n += m.text.find(what) != std::string::npos;
  return n;
}

}  // namespace

TEST(Notify, ReadyWatchdogAndStall) {
  NotifyRig rig;
  rig.start();
  auto first = rig.collect(1.0);
  ASSERT_GE(count(first, "READY=1"), 1) << "no READY=1";
  // READY first: nothing claims liveness before the bus is open.
  ASSERT_NE(first[0].text.find("READY=1"), std::string::npos);
  EXPECT_GE(count(first, "WATCHDOG=1"), 4) << "pings at about half of 200 ms";

  kill(rig.pid(), SIGUSR1);  // test hook: stall the sending thread
  // Pings already on their way: the main loop sees the signal, the idle sending thread leaves
  // its 100 ms wait into the stall, the watchdog saw its last progress up to 100 ms before;
  // on a loaded host that is more than 0.2 s.
  rig.collect(0.4);
  const auto stalled = rig.collect(0.8);
  EXPECT_EQ(count(stalled, "WATCHDOG=1"), 0) << "a stalled scheduler must not ping";

  kill(rig.pid(), SIGUSR2);  // resume
  const auto resumed = rig.collect(0.6);
  EXPECT_GE(count(resumed, "WATCHDOG=1"), 2);

  kill(rig.pid(), SIGTERM);
  const auto last = rig.collect(0.3);
  EXPECT_GE(count(last, "STOPPING=1"), 1);
  EXPECT_EQ(rig.wait_exit(), 0);
}
