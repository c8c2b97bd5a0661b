// Ball detection on rendered 640x480 frames with known ground truth: lighting, noise, occlusion,
// an oblique camera, and frames without a ball (with blue things that are not a ball).
#include <algorithm>  // std::max, std::sort
#include <cstdio>     // std::printf
#include <vector>     // std::vector

#include <gtest/gtest.h>          // TEST, EXPECT_*
#include <opencv2/imgcodecs.hpp>  // cv::imwrite
#include <opencv2/imgproc.hpp>    // cv::moments

#include "pinarray/tracker/detector.hpp"  // BallDetector
#include "pinarray/tracker/renderer.hpp"  // Renderer
#include "scenes.hpp"                     // random_surface, random_lighting, bar_over

using namespace pinarray::tracker;

namespace {

struct Stats {
  std::vector<double> err;
  int missed = 0;
  double mean() const {
    double s = 0;
    for (double e : err) s += e;
    return err.empty() ? 1e9 : s / static_cast<double>(err.size());
  }
  double pct(double p) const {
    std::vector<double> v = err;
    std::sort(v.begin(), v.end());
    return v.empty() ? 1e9 : v[static_cast<size_t>(p * static_cast<double>(v.size() - 1))];
  }
};

// Renders n frames of a ball at random places and reports the detection error against truth.
Stats run(const CameraModel& cam, int n, uint64_t seed, double occl_lo, double occl_hi,
          const char* png = nullptr) {
  ArrayGeometry g;
  BallSpec b;
  Renderer ren(g, b, cam);
  BallDetector det;
  cv::RNG rng(seed);
  Stats st;
  for (int i = 0; i < n; ++i) {
    double x = rng.uniform(2.0, g.cols - 3.0), y = rng.uniform(2.0, g.rows - 3.0);
    SceneState s;
    s.heights = test::random_surface(g, rng, x, y);
    double z = s.heights[static_cast<size_t>(std::lround(y) * g.cols + std::lround(x))];
    s.ball_centre_m = {x * g.pitch_m, y * g.pitch_m, z * g.stroke_m + b.radius_m};
    RenderTruth t;
    Lighting l = test::random_lighting(rng);
    // First render without occluders to learn where the ball is, then with them.
    ren.render(s, Lighting{}, rng, &t);
    if (occl_hi > 0) {
      double f = rng.uniform(occl_lo, occl_hi);
      s.occluders.push_back(test::bar_over(t.centre_px, t.radius_px, f, rng.uniform(0.0, 6.283)));
    }
    cv::Mat img = ren.render(s, l, rng, &t);
    if (png && i == 0) cv::imwrite(png, img);
    Detection d = det.detect(img);
    if (!d.found) {
      ++st.missed;
      std::printf("missed frame %d: %s\n", i, d.reject.c_str());
      continue;
    }
    st.err.push_back(cv::norm(d.centre - t.centre_px));
  }
  std::printf("n=%d found=%zu mean=%.3f px p95=%.3f max=%.3f\n", n, st.err.size(), st.mean(),
              st.pct(0.95), st.pct(1.0));
  return st;
}

}  // namespace

// The analytic ellipse centre is the centroid of the ball's rendered coverage (flat colour,
// no noise, black background): the ground truth the other tests use is right.
TEST(TrackerRender, SilhouetteCentreIsCoverageCentroid) {
  ArrayGeometry g;
  BallSpec b;
  for (const CameraModel& cam : {CameraModel::top_view(g), CameraModel::oblique_view(g)}) {
    Renderer ren(g, b, cam);
    ren.cover_albedo = ren.base_albedo = ren.table_albedo = {0, 0, 0};
    ren.ball_albedo = {1, 1, 1};
    Lighting l;
    l.ambient = 1.0;
    l.specular = 0;
    l.noise_sigma = 0;
    l.blur_sigma = 0;
    SceneState s;
    s.heights.assign(static_cast<size_t>(g.rows * g.cols), 0.0);
    s.ball_centre_m = {1.5 * g.pitch_m, 12.5 * g.pitch_m, 0.12};  // far off axis
    cv::RNG rng(1);
    RenderTruth t;
    cv::Mat img = ren.render(s, l, rng, &t);
    cv::Mat grey;
    cv::extractChannel(img, grey, 0);
    cv::Moments m = cv::moments(grey, false);
    cv::Point2d c(m.m10 / m.m00, m.m01 / m.m00);
    EXPECT_LT(cv::norm(c - t.centre_px), 0.05) << c << " vs " << t.centre_px;
    // And off axis the ellipse centre is not the projected sphere centre (why it matters).
    EXPECT_GT(cv::norm(t.projected_px - t.centre_px), 0.1);
  }
}

TEST(TrackerDetect, TopViewLightingAndNoise) {
  Stats st = run(CameraModel::top_view(ArrayGeometry{}), 150, 11, 0, 0,
                 TRACKER_TEST_OUT "/detect_top.png");
  EXPECT_EQ(st.missed, 0);
  EXPECT_LT(st.mean(), 1.0);
  EXPECT_LT(st.pct(1.0), 2.0);
}

TEST(TrackerDetect, TopViewPartialOcclusion) {
  Stats st = run(CameraModel::top_view(ArrayGeometry{}), 150, 12, 0.10, 0.35,
                 TRACKER_TEST_OUT "/detect_occluded.png");
  EXPECT_LE(st.missed, 3);  // of 150, with up to 35 % of the disc hidden
  EXPECT_LT(st.mean(), 1.0);
}

TEST(TrackerDetect, ObliqueView) {
  Stats st = run(CameraModel::oblique_view(ArrayGeometry{}), 100, 13, 0, 0,
                 TRACKER_TEST_OUT "/detect_oblique.png");
  EXPECT_EQ(st.missed, 0);
  EXPECT_LT(st.mean(), 1.0);
}

// No ball: random surfaces and lighting, with a blue strip, a small sticker and a blue square of
// the ball's size on the covers. Not one of them may be reported as the ball.
TEST(TrackerDetect, NoFalseDetectionWithoutBall) {
  ArrayGeometry g;
  Renderer ren(g, BallSpec{}, CameraModel::top_view(g));
  BallDetector det;
  cv::RNG rng(21);
  int false_hits = 0;
  for (int i = 0; i < 150; ++i) {
    SceneState s;
    s.ball = false;
    s.heights = test::random_surface(g, rng, rng.uniform(0.0, 15.0), rng.uniform(0.0, 15.0));
    auto at = [&](double w, double h) {
      cv::Point2d c(rng.uniform(100.0, 540.0), rng.uniform(80.0, 400.0));
      double a = rng.uniform(0.0, CV_PI);
      cv::Point2d u(std::cos(a), std::sin(a)), v(-u.y, u.x);
      return std::vector<cv::Point2d>{c - u * w - v * h, c + u * w - v * h, c + u * w + v * h,
                                      c - u * w + v * h};
    };
    int k = i % 4;
    if (k == 1) s.distractors.push_back(at(60, 6));   // a blue strip (cable, ruler)
    if (k == 2) s.distractors.push_back(at(5, 5));    // a sticker
    if (k == 3) s.distractors.push_back(at(38, 38));  // a square of the ball's size
    cv::Mat img = ren.render(s, test::random_lighting(rng), rng);
    if (i == 3) cv::imwrite(TRACKER_TEST_OUT "/detect_noball.png", img);
    Detection d = det.detect(img);
    if (d.found) {
      ++false_hits;
      std::printf("false detection in frame %d (kind %d) at %.1f %.1f r=%.1f\n", i, k, d.centre.x,
                  d.centre.y, d.radius);
    }
  }
  EXPECT_EQ(false_hits, 0);
}
