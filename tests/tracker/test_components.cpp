// Tracker parts on their own: calibration (file round trip, bad input), image-sequence input,
// Kalman estimate and gating, the controller's term (checked with the modules' pa_eval), and a
// plan over real LCM.
#include <atomic>      // std::atomic
#include <cstdio>      // std::remove
#include <filesystem>  // std::filesystem
#include <fstream>     // std::ofstream
#include <string>      // std::string
#include <unistd.h>    // getpid

#include <gtest/gtest.h>          // TEST, EXPECT_*
#include <lcm/lcm-cpp.hpp>        // lcm::LCM
#include <opencv2/imgcodecs.hpp>  // cv::imwrite

#include "pinarray/term_eval.h"                  // pa_eval, pa_geom_init
#include "pinarray/tracker/closed_loop_sim.hpp"  // calibrate_with_ball
#include "pinarray/tracker/controller.hpp"       // RbfController, rbf_msg, rbf_plan
#include "pinarray/tracker/estimator.hpp"        // BallEstimator
#include "pinarray/tracker/frame_source.hpp"     // VideoCaptureSource
#include "pinarray/tracker/plan_publisher.hpp"   // LcmPlanSink
#include "pinarray/tracker/surface.hpp"          // sample_heights

using namespace pinarray::tracker;
namespace fs = std::filesystem;

namespace {
fs::path tmpdir(const std::string& name) {
  fs::path p =
      fs::temp_directory_path() / ("pinarray_tracker_" + name + "_" + std::to_string(getpid()));
  fs::create_directories(p);
  return p;
}
SceneState ball_at(const ArrayGeometry& g, cv::Point2d a) {
  SceneState s;
  s.heights.assign(static_cast<size_t>(g.rows * g.cols), g.level);
  s.ball_centre_m = {a.x * g.pitch_m, a.y * g.pitch_m, g.level * g.stroke_m + 0.04};
  return s;
}
}  // namespace

TEST(TrackerCalibration, BallCalibrationMapsDetectionsToModules) {
  ArrayGeometry g;
  for (const CameraModel& cam : {CameraModel::top_view(g), CameraModel::oblique_view(g)}) {
    Renderer ren(g, BallSpec{}, cam);
    std::string err;
    auto cal = calibrate_with_ball(ren, &err);
    ASSERT_TRUE(cal) << err;
    BallDetector det;
    cv::RNG rng(5);
    double worst = 0;
    for (int i = 0; i < 30; ++i) {
      cv::Point2d a(rng.uniform(1.5, 13.5), rng.uniform(1.5, 13.5));
      Detection d = det.detect(ren.render(ball_at(g, a), Lighting{}, rng));
      ASSERT_TRUE(d.found);
      worst = std::max(worst, cv::norm(cal->to_array(d.centre) - a));
    }
    EXPECT_LT(worst, 0.05);  // modules (1 mm) anywhere on the array, on a flat surface
  }
}

TEST(TrackerCalibration, FileRoundTripAndBadInput) {
  std::string err;
  std::vector<cv::Point2d> img{{100, 400}, {540, 410}, {530, 60}, {110, 50}};
  std::vector<cv::Point2d> arr{{2, 2}, {13, 2}, {13, 13}, {2, 13}};
  auto c = Calibration::from_points(img, arr, 16, 16, &err);
  ASSERT_TRUE(c) << err;
  c->ball_radius_px = 41.5;
  fs::path d = tmpdir("cal");
  std::string file = (d / "cal.yaml").string();
  ASSERT_TRUE(c->save(file, &err)) << err;
  auto l = Calibration::load(file, &err);
  ASSERT_TRUE(l) << err;
  EXPECT_NEAR(l->ball_radius_px, 41.5, 1e-9);
  for (int i = 0; i < 4; ++i)
    EXPECT_LT(cv::norm(l->to_array(img[static_cast<size_t>(i)]) - arr[static_cast<size_t>(i)]),
              1e-6);
  // Collinear points, too few points, a missing file, a file that is not a calibration, a
  // matrix that does not fit its points: each a clear error, never a calibration.
  EXPECT_FALSE(Calibration::from_points({{0, 0}, {1, 1}, {2, 2}, {5, 0}}, arr, 16, 16, &err));
  EXPECT_NE(err.find("collinear"), std::string::npos) << err;
  EXPECT_FALSE(Calibration::from_points({{0, 0}}, {{0, 0}}, 16, 16, &err));
  EXPECT_FALSE(Calibration::load((d / "missing.yaml").string(), &err));
  std::ofstream((d / "junk.yaml").string()) << "%YAML:1.0\nfoo: 1\n";
  EXPECT_FALSE(Calibration::load((d / "junk.yaml").string(), &err));
  EXPECT_NE(err.find("not a pinarray tracker calibration"), std::string::npos) << err;
  Calibration bad = *c;
  bad.H(0, 2) += 3.0;
  ASSERT_TRUE(bad.save((d / "bad.yaml").string(), &err));
  EXPECT_FALSE(Calibration::load((d / "bad.yaml").string(), &err));
  std::ofstream((d / "garbage.yaml").string()) << "\x01\x02 not yaml {{{";
  EXPECT_FALSE(Calibration::load((d / "garbage.yaml").string(), &err));
  fs::remove_all(d);
}

// Rendered frames written as PNGs and read back through cv::VideoCapture's image sequence.
TEST(TrackerInput, ImageSequenceThroughVideoCapture) {
  ArrayGeometry g;
  Renderer ren(g, BallSpec{}, CameraModel::top_view(g));
  fs::path d = tmpdir("seq");
  cv::RNG rng(9);
  std::vector<cv::Point2d> truth;
  for (int i = 0; i < 6; ++i) {
    RenderTruth t;
    cv::Mat f = ren.render(ball_at(g, {3.0 + 1.7 * i, 5.0 + 0.5 * i}), Lighting{}, rng, &t);
    char name[64];
    std::snprintf(name, sizeof name, "f_%03d.png", i);
    ASSERT_TRUE(cv::imwrite((d / name).string(), f));
    truth.push_back(t.centre_px);
  }
  VideoCaptureSource src((d / "f_%03d.png").string());
  ASSERT_TRUE(src.ok()) << src.error();
  BallDetector det;
  Frame f;
  int n = 0;
  while (src.read(&f)) {
    ASSERT_LT(n, 6);
    EXPECT_EQ(f.bgr.size(), cv::Size(640, 480));
    Detection dd = det.detect(f.bgr);
    ASSERT_TRUE(dd.found) << dd.reject;
    EXPECT_LT(cv::norm(dd.centre - truth[static_cast<size_t>(n)]), 1.0);
    ++n;
  }
  EXPECT_EQ(n, 6);
  EXPECT_NE(src.error().find("end of"), std::string::npos) << src.error();
  VideoCaptureSource none((d / "nothing_%03d.png").string());
  EXPECT_FALSE(none.ok());
  EXPECT_FALSE(none.error().empty());
  fs::remove_all(d);
}

TEST(TrackerEstimate, ConstantVelocityAndGating) {
  BallEstimator e;
  cv::RNG rng(4);
  const cv::Point2d v(4.7, -2.0);  // modules/s (10 cm/s)
  cv::Point2d vsum(0, 0);
  for (int i = 0; i <= 60; ++i) {
    double t = i / 60.0;
    // 0.01 modules = 0.2 px, the detector's error on rendered frames.
    cv::Point2d z = cv::Point2d(3, 9) + v * t + cv::Point2d(rng.gaussian(0.01), rng.gaussian(0.01));
    e.predict(t);
    ASSERT_TRUE(e.update(z, t)) << i;
    if (i >= 20) {
      EXPECT_LT(cv::norm(e.velocity() - v), 1.0) << i;
    }
    if (i >= 41) vsum += e.velocity();
  }
  EXPECT_LT(cv::norm(vsum / 20.0 - v), 0.25);
  EXPECT_LT(cv::norm(e.position() - (cv::Point2d(3, 9) + v)), 0.03);
  // A detection 3 modules off the prediction (a blue thing elsewhere) is not the ball.
  double t = 61 / 60.0;
  e.predict(t);
  EXPECT_FALSE(e.update(cv::Point2d(3, 9) + v * t + cv::Point2d(3, 0), t));
}

// The term the controller asks for, evaluated by the modules' own fixed-point pa_eval, has its
// slope at the ball pointing where the controller wants the ball to accelerate.
TEST(TrackerControl, TermPushesBallTowardsTheReference) {
  ArrayGeometry g;
  RbfController ctl(g, BallSpec{});
  const auto& p = ctl.params();
  EXPECT_NEAR(ctl.offset_for(ctl.accel_at(0.9)), 0.9, 1e-6);
  EXPECT_NEAR(ctl.offset_for(1e9), p.sigma / std::sqrt(2.0), 1e-9);
  cv::RNG rng(2);
  for (int i = 0; i < 50; ++i) {
    RefPoint ref;
    ref.p = {rng.uniform(4.0, 11.0), rng.uniform(4.0, 11.0)};
    // 0.4 .. 1.5 modules off: where control acts (closer in, the slope between modules is
    // shaped by how the surface is interpolated more than by the term).
    double ang = rng.uniform(0.0, 2 * CV_PI), dist = rng.uniform(0.4, 1.5);
    cv::Point2d ball = ref.p + cv::Point2d(std::cos(ang), std::sin(ang)) * dist;
    RbfTerm t = ctl.closed_loop(ref, ball, {0, 0});
    pa_msg m = rbf_msg(t);
    EXPECT_EQ(m.f[PA_T_RBF_A], -4096);  // -0.25 stroke in 2^-14 stroke
    EXPECT_EQ(m.f[PA_T_RBF_W], 6554);   // 16384 / 2.5
    std::vector<double> h(static_cast<size_t>(g.rows * g.cols));
    for (int r = 0; r < g.rows; ++r)
      for (int c = 0; c < g.cols; ++c) {
        pa_geom geo;
        ASSERT_EQ(pa_geom_init(&geo, static_cast<uint8_t>(c), static_cast<uint8_t>(r), 16, 16), 0);
        h[static_cast<size_t>(r * 16 + c)] = g.level + pa_eval(&geo, &m) / 65536.0;
      }
    HeightSample s = sample_heights(h, g.rows, g.cols, ball);
    cv::Point2d downhill = -s.grad, want = ref.p - ball;
    double cosang = downhill.dot(want) / (cv::norm(downhill) * cv::norm(want));
    EXPECT_GT(cosang, 0.93) << "ball " << ball << " ref " << ref.p;
    // And about as hard as asked (the inversion of the Gaussian's slope), up to the maximum.
    double asked = std::min(p.kp * dist, ctl.max_accel());
    double got =
        9.81 / (1 + BallSpec{}.inertia_k) * cv::norm(s.grad) * g.stroke_m / g.pitch_m / g.pitch_m;
    EXPECT_NEAR(got / asked, 1.0, 0.3) << "dist " << dist;  // between modules: interpolated
  }
  // The plan: one T_RBF item, replace set, DISPLAY_RAW, encodable by the real codec.
  pinarray::plan_t plan = rbf_plan(RbfTerm{-0.25, 2.5, {7.5, 7.5}}, 42, 1, 16, 16);
  ASSERT_EQ(plan.num_items, 1);
  EXPECT_EQ(plan.items[0].kind, PA_K_T_RBF);
  EXPECT_TRUE(plan.items[0].replace);
  EXPECT_EQ(plan.display, pinarray::plan_t::DISPLAY_RAW);
  EXPECT_EQ(plan.items[0].field[PA_T_RBF_DX], 480);
  pa_msg m = rbf_msg(RbfTerm{-0.25, 2.5, {7.5, 7.5}});
  pa_frame fr;
  uint8_t clamped = 0;
  EXPECT_EQ(pa_encode(&m, &fr, &clamped), PA_OK);
  EXPECT_EQ(fr.id, PA_ID(PA_FC_TERM, PA_TERM_REPLACE | 5));
  bool cl = false;
  rbf_msg(RbfTerm{-5.0, 2.5, {7.5, 7.5}}, &cl);  // beyond +-2 strokes: reported, clamped
  EXPECT_TRUE(cl);
}

// A plan and a status over real LCM (UDP multicast, ttl 0), on channels of this process only.
TEST(TrackerLcm, PlanAndStatusArriveIntact) {
  lcm::LCM lcm("udpm://239.255.76.67:7667?ttl=0");
  ASSERT_TRUE(lcm.good());
  std::string sfx = "_TEST_" + std::to_string(getpid());
  LcmPlanSink sink(lcm, kPlanChannel + sfx, kStatusChannel + sfx);
  struct Rx {
    std::atomic<int> plans{0}, statuses{0};
    pinarray::plan_t last;
    void plan(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* p) {
      last = *p;
      ++plans;
    }
    void status(const lcm::ReceiveBuffer*, const std::string&, const pinarray::tracker_status_t*) {
      ++statuses;
    }
  } rx;
  lcm.subscribe(kPlanChannel + sfx, &Rx::plan, &rx);
  lcm.subscribe(kStatusChannel + sfx, &Rx::status, &rx);
  ASSERT_TRUE(sink.publish(rbf_plan(RbfTerm{-0.2, 3.0, {4.25, 9.5}}, 7, 123, 16, 16)));
  pinarray::tracker_status_t st{};
  st.version = pinarray::tracker_status_t::VERSION;
  sink.status(st);
  for (int i = 0; i < 20 && (rx.plans < 1 || rx.statuses < 1); ++i) lcm.handleTimeout(100);
  ASSERT_EQ(rx.plans, 1);
  EXPECT_EQ(rx.statuses, 1);
  EXPECT_EQ(rx.last.plan_id, 7);
  EXPECT_EQ(rx.last.source, "tracker");
  EXPECT_EQ(rx.last.items[0].field[PA_T_RBF_DX], 272);
  EXPECT_EQ(rx.last.items[0].field[PA_T_RBF_DY], 608);
}
