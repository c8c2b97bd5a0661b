// pinarray-viewer: live height maps of array_state_t (OpenCV window, or PNG frames headless),
// from LCM or straight from an lcm-logger file.
#include <CLI/CLI.hpp>      // CLI::App, CLI11_PARSE
#include <lcm/lcm-cpp.hpp>  // lcm::LCM, lcm::LogFile

#include <atomic>      // std::atomic
#include <csignal>     // std::signal
#include <cstdio>      // std::fprintf, std::snprintf
#include <cstdlib>     // std::getenv
#include <filesystem>  // std::filesystem::create_directories
#include <string>      // std::string

#include <opencv2/highgui.hpp>    // cv::imshow, cv::waitKey
#include <opencv2/imgcodecs.hpp>  // cv::imwrite

#include "height_map.hpp"              // render
#include "pinarray/array_state_t.hpp"  // pinarray::array_state_t

namespace {
std::atomic<bool> g_stop{false};
void on_signal(int) {
  g_stop = true;
}

struct Sink {
  std::string out_dir;
  bool window = false;
  int cell = 40;
  double fps = 5.0;  // frames per second of message time (utime)
  long max_frames = 0;
  long written = 0, received = 0, bad = 0;
  int64_t last_utime = 0;

  void show(const pinarray::array_state_t& s) {
    ++received;
    if (written > 0 && fps > 0 && s.utime - last_utime < static_cast<int64_t>(1e6 / fps)) return;
    last_utime = s.utime;
    const cv::Mat img = pinarray::viewer::render(s, cell);
    if (window) {
      cv::imshow("pinarray", img);
      if (cv::waitKey(1) == 27) g_stop = true;
    }
    if (!out_dir.empty()) {
      char name[64];
      std::snprintf(name, sizeof name, "/frame_%06ld.png", written);
      if (!cv::imwrite(out_dir + name, img)) {
        std::fprintf(stderr, "pinarray-viewer: cannot write %s%s\n", out_dir.c_str(), name);
        g_stop = true;
      }
    }
    ++written;
    if (max_frames > 0 && written >= max_frames) g_stop = true;
  }
  void handle(const lcm::ReceiveBuffer*, const std::string&, const pinarray::array_state_t* s) {
    show(*s);
  }
};
}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Height maps of the array: target, predicted, simulated/measured"};
  Sink sink;
  std::string channel = "PINARRAY_ARRAY", url, log;
  bool no_window = false;
  app.add_option("--channel", channel, "array_state_t channel");
  app.add_option("--lcm-url", url, "LCM URL (default: LCM's own)");
  app.add_option("--log", log, "read an lcm-logger file instead of the network")
      ->check(CLI::ExistingFile);
  app.add_option("--out", sink.out_dir, "write PNG frames into this directory");
  app.add_option("--fps", sink.fps, "frames per second of message time (0: every message)");
  app.add_option("--frames", sink.max_frames, "stop after this many frames (0: never)");
  app.add_option("--cell", sink.cell, "pixels per module");
  app.add_flag("--no-window", no_window, "never open a window");
  CLI11_PARSE(app, argc, argv);
  sink.window = !no_window && std::getenv("DISPLAY") != nullptr;
  if (!sink.window && sink.out_dir.empty()) sink.out_dir = "pinarray-frames";
  if (!sink.out_dir.empty()) std::filesystem::create_directories(sink.out_dir);
  std::signal(SIGINT, on_signal);
  std::signal(SIGTERM, on_signal);
  if (!log.empty()) {
    lcm::LogFile f(log, "r");
    if (!f.good()) {
      std::fprintf(stderr, "pinarray-viewer: cannot read %s\n", log.c_str());
      return 1;
    }
    while (!g_stop) {
      const lcm::LogEvent* e = f.readNextEvent();
      if (!e) break;
      if (e->channel != channel) continue;
      pinarray::array_state_t s;
      if (s.decode(e->data, 0, e->datalen) < 0) {
        ++sink.bad;  // a bad message loses nothing else
        continue;
      }
      sink.show(s);
    }
  } else {
    lcm::LCM lc(url);
    if (!lc.good()) {
      std::fprintf(stderr, "pinarray-viewer: LCM is not available\n");
      return 1;
    }
    lc.subscribe(channel, &Sink::handle, &sink);
    while (!g_stop) lc.handleTimeout(100);
  }
  std::fprintf(stderr, "pinarray-viewer: %ld messages, %ld frames%s%s, %ld undecodable\n",
               sink.received, sink.written, sink.out_dir.empty() ? "" : " in ",
               sink.out_dir.c_str(), sink.bad);
  return 0;
}
