// Viewer: renders array states (and rejects malformed ones) from an lcm-logger file into PNGs.
#include <gtest/gtest.h>  // TEST, EXPECT_*

#include <lcm/lcm-cpp.hpp>  // lcm::LogFile, lcm::LogEvent

#include <cstdlib>     // std::system
#include <filesystem>  // std::filesystem
#include <string>      // std::string
#include <vector>      // std::vector

#include <opencv2/imgcodecs.hpp>  // cv::imread

#include "height_map.hpp"              // pinarray::viewer::render
#include "pinarray/array_state_t.hpp"  // pinarray::array_state_t

namespace fs = std::filesystem;

namespace {
pinarray::array_state_t state(int rows, int cols, int64_t utime, float h) {
  pinarray::array_state_t s;
  s.utime = utime;
  s.rows = static_cast<int16_t>(rows);
  s.cols = static_cast<int16_t>(cols);
  s.n = rows * cols;
  s.target.assign(static_cast<size_t>(s.n), h);
  s.predicted.assign(static_cast<size_t>(s.n), h);
  s.position.assign(static_cast<size_t>(s.n), h * 0.9f);
  return s;
}
}  // namespace

TEST(Viewer, RendersThreePanelsAndFlagsBadFrames) {
  const cv::Mat ok = pinarray::viewer::render(state(4, 4, 0, 0.5f), 40);
  EXPECT_EQ(ok.cols, 3 * 160);
  EXPECT_GT(ok.rows, 160);
  pinarray::array_state_t bad = state(4, 4, 0, 0.5f);
  bad.rows = 3;  // 3 x 4 != 16
  const cv::Mat b = pinarray::viewer::render(bad, 40);
  EXPECT_EQ(b.at<cv::Vec3b>(5, 5), cv::Vec3b(0, 0, 200));
}

TEST(Viewer, LogFileToPngFrames) {
  const fs::path dir = fs::temp_directory_path() / "pinarray_viewer_test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::string log = (dir / "run.lcmlog").string();
  {
    lcm::LogFile f(log, "w");
    ASSERT_TRUE(f.good());
    for (int i = 0; i < 10; ++i) {
      pinarray::array_state_t s = state(4, 4, i * 100000, 0.1f * static_cast<float>(i));
      std::vector<uint8_t> buf(static_cast<size_t>(s.getEncodedSize()));
      s.encode(buf.data(), 0, static_cast<int>(buf.size()));
      lcm::LogEvent e{};
      e.eventnum = i;
      e.timestamp = s.utime;
      e.channel = "PINARRAY_ARRAY";
      e.datalen = static_cast<int32_t>(buf.size());
      e.data = buf.data();
      f.writeEvent(&e);
      // Garbage on the same channel must be skipped, not crash the viewer.
      uint8_t junk[5] = {1, 2, 3, 4, 5};
      e.datalen = 5;
      e.data = junk;
      f.writeEvent(&e);
    }
  }
  const std::string cmd = std::string(PINARRAY_VIEWER) + " --no-window --fps 0 --log " + log +
                          " --out " + (dir / "frames").string();
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  int n = 0;
  for (const auto& e : fs::directory_iterator(dir / "frames")) {
    EXPECT_FALSE(cv::imread(e.path().string()).empty());
    ++n;
  }
  EXPECT_EQ(n, 10);
}
