// Benchmarks: detection per 640x480 frame (whole-frame search and tracked window), rendering.
#include <benchmark/benchmark.h>  // BENCHMARK, benchmark::State

#include <opencv2/core.hpp>  // cv::setNumThreads, cv::RNG

#include "pinarray/tracker/detector.hpp"  // BallDetector
#include "pinarray/tracker/renderer.hpp"  // Renderer

using namespace pinarray::tracker;

namespace {

// A typical frame: ball off centre on a dip, default lighting with noise.
struct Frame {
  cv::Mat img;
  RenderTruth truth;
  Frame() {
    ArrayGeometry g;
    Renderer ren(g, BallSpec{}, CameraModel::top_view(g));
    SceneState s;
    s.heights.assign(static_cast<size_t>(g.rows * g.cols), g.level);
    s.ball_centre_m = {5.3 * g.pitch_m, 9.6 * g.pitch_m, g.level * g.stroke_m + 0.04};
    Lighting l;
    l.noise_sigma = 5;
    cv::RNG rng(3);
    img = ren.render(s, l, rng, &truth);
  }
};
const Frame& frame() {
  static Frame f;
  return f;
}

void BM_DetectWholeFrame(benchmark::State& st) {
  cv::setNumThreads(1);  // one core, as the goal says
  BallDetector det;
  const Frame& f = frame();
  for (auto _ : st) benchmark::DoNotOptimize(det.detect(f.img));
}
BENCHMARK(BM_DetectWholeFrame)->Unit(benchmark::kMicrosecond);

void BM_DetectTrackedWindow(benchmark::State& st) {
  cv::setNumThreads(1);
  BallDetector det;
  const Frame& f = frame();
  int m = static_cast<int>(f.truth.radius_px * 1.5) + 10;
  cv::Rect roi(static_cast<int>(f.truth.centre_px.x) - m, static_cast<int>(f.truth.centre_px.y) - m,
               2 * m, 2 * m);
  for (auto _ : st) benchmark::DoNotOptimize(det.detect_in(f.img, roi));
}
BENCHMARK(BM_DetectTrackedWindow)->Unit(benchmark::kMicrosecond);

void BM_DetectFullResolutionOnly(benchmark::State& st) {
  cv::setNumThreads(1);
  DetectorParams p;
  p.coarse_search = false;
  BallDetector det(p);
  const Frame& f = frame();
  for (auto _ : st) benchmark::DoNotOptimize(det.detect(f.img));
}
BENCHMARK(BM_DetectFullResolutionOnly)->Unit(benchmark::kMicrosecond);

void BM_RenderFrame(benchmark::State& st) {
  cv::setNumThreads(1);
  ArrayGeometry g;
  Renderer ren(g, BallSpec{}, CameraModel::top_view(g));
  SceneState s;
  s.heights.assign(static_cast<size_t>(g.rows * g.cols), g.level);
  s.ball_centre_m = {5.3 * g.pitch_m, 9.6 * g.pitch_m, g.level * g.stroke_m + 0.04};
  Lighting l;
  cv::RNG rng(3);
  for (auto _ : st) benchmark::DoNotOptimize(ren.render(s, l, rng));
}
BENCHMARK(BM_RenderFrame)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
