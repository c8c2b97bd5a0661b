// Where frames come from: a small interface with a cv::VideoCapture implementation (V4L2 device,
// video file, image sequence); the simulated camera (sim_camera.hpp) implements it too.
#pragma once

#include <cstdint>  // int64_t
#include <memory>   // std::unique_ptr
#include <string>   // std::string

#include <opencv2/core.hpp>     // cv::Mat
#include <opencv2/videoio.hpp>  // cv::VideoCapture

namespace pinarray::tracker {

struct Frame {
  cv::Mat bgr;
  int64_t utime = 0;  // capture time, microseconds (wall clock, or simulated time)
  int64_t index = 0;
};

class FrameSource {
 public:
  virtual ~FrameSource() = default;
  // Next frame; false at the end of a file/sequence or when the camera failed (see error()).
  virtual bool read(Frame* f) = 0;
  virtual std::string describe() const = 0;
  virtual std::string error() const { return {}; }
};

// "/dev/video0" or "0": V4L2 camera; "clip.avi": video file; "frames/img_%04d.png": sequence.
class VideoCaptureSource : public FrameSource {
 public:
  explicit VideoCaptureSource(std::string uri, int width = 640, int height = 480, double fps = 60);
  bool ok() const { return cap_.isOpened(); }
  bool read(Frame* f) override;
  std::string describe() const override { return uri_; }
  std::string error() const override { return err_; }

 private:
  std::string uri_, err_;
  cv::VideoCapture cap_;
  int64_t n_ = 0;
  bool live_ = false;  // a device: timestamps are the wall clock at grab
};

int64_t now_utime();  // CLOCK_REALTIME, microseconds (what plan_t.utime uses)

}  // namespace pinarray::tracker
