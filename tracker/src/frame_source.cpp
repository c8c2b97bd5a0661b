// cv::VideoCapture frame source: V4L2 devices, video files and image sequences.
#include "pinarray/tracker/frame_source.hpp"

#include <cctype>   // std::isdigit
#include <chrono>   // std::chrono::system_clock
#include <utility>  // std::move

namespace pinarray::tracker {

int64_t now_utime() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

VideoCaptureSource::VideoCaptureSource(std::string uri, int width, int height, double fps)
    : uri_(std::move(uri)) {
  bool digits = !uri_.empty();
  for (char c : uri_) digits = digits && std::isdigit(static_cast<unsigned char>(c));
  live_ = digits || uri_.rfind("/dev/video", 0) == 0;
  try {
    if (digits)
      cap_.open(std::stoi(uri_), cv::CAP_V4L2);
    else if (live_)
      cap_.open(uri_, cv::CAP_V4L2);
    else
      cap_.open(uri_, cv::CAP_ANY);  // file or printf-style image sequence
  } catch (const cv::Exception& e) {
    err_ = e.what();
  }
  if (!cap_.isOpened()) {
    if (err_.empty()) err_ = "cv::VideoCapture cannot open '" + uri_ + "'";
    return;
  }
  if (live_) {
    // Ask for the tracker's format; a camera that cannot do it keeps its own (read() reports).
    cap_.set(cv::CAP_PROP_FRAME_WIDTH, width);
    cap_.set(cv::CAP_PROP_FRAME_HEIGHT, height);
    cap_.set(cv::CAP_PROP_FPS, fps);
    cap_.set(cv::CAP_PROP_BUFFERSIZE, 1);  // the newest frame, not a queue of old ones
  }
}

bool VideoCaptureSource::read(Frame* f) {
  if (!cap_.isOpened()) return false;
  if (!cap_.grab()) {
    err_ = live_ ? "camera stopped delivering frames" : "end of " + uri_;
    return false;
  }
  int64_t t = now_utime();
  if (!cap_.retrieve(f->bgr) || f->bgr.empty()) {
    err_ = "cannot decode frame " + std::to_string(n_);
    return false;
  }
  if (f->bgr.type() != CV_8UC3) {
    err_ = "frame is not 8-bit BGR";
    return false;
  }
  f->index = n_++;
  // Files carry their own clock (position in ms) so replaying keeps real frame intervals.
  f->utime = live_ ? t : static_cast<int64_t>(cap_.get(cv::CAP_PROP_POS_MSEC) * 1000.0);
  if (!live_ && f->utime <= 0) f->utime = f->index * 1000000 / 60;
  return true;
}

}  // namespace pinarray::tracker
