// pinarray-tracker: camera -> ball -> Gaussian RBF plans at 60 Hz on LCM (run), calibration,
// the lock-step simulation with its plot (sim), and the frame -> bus latency measurement.
#include <algorithm>  // std::sort
#include <atomic>     // std::atomic
#include <chrono>     // std::chrono
#include <cmath>      // std::exp
#include <map>        // std::map
#include <csignal>    // std::signal
#include <cstdio>     // std::printf, std::fprintf
#include <mutex>      // std::mutex
#include <sstream>    // std::istringstream
#include <thread>     // std::thread, std::this_thread::sleep_until
#include <vector>     // std::vector

#include <CLI/CLI.hpp>            // CLI::App
#include <lcm/lcm-cpp.hpp>        // lcm::LCM
#include <opencv2/imgcodecs.hpp>  // cv::imread, cv::imwrite

#include "pinarray/tracker/closed_loop_sim.hpp"  // run_sim, calibrate_with_ball, plot_paths
#include "pinarray/tracker/frame_source.hpp"     // VideoCaptureSource
#include "pinarray/tracker/sim_camera.hpp"       // SimCamera
#include "pinarray/tracker/surface.hpp"          // LocalSurface, ExternalSurface
#include "pinarray/tracker/tracker_loop.hpp"     // Tracker
#include "pinarray/status_t.hpp"                 // pinarray::status_t (daemon status, --to-bus)

using namespace pinarray::tracker;

namespace {

std::atomic<bool> g_stop{false};

// "x,y;x,y;..." -> points; false with a message on anything else.
bool parse_points(const std::string& s, std::vector<cv::Point2d>* out, std::string* err) {
  std::istringstream is(s);
  std::string item;
  while (std::getline(is, item, ';')) {
    std::istringstream ps(item);
    double x, y;
    char c = 0;
    if (!(ps >> x >> c >> y) || c != ',') {
      *err = "'" + item + "' is not x,y";
      return false;
    }
    out->push_back({x, y});
  }
  return true;
}

struct Common {
  int rows = 16, cols = 16;
  double pitch_mm = 21.25;
  std::string path = "rect:8,6";
  double speed = 0.10;
  bool open_loop = false;
  double amplitude = -0.25, sigma = 2.5, kp = 36, kd = 9.6, latency = 0.07;
  void add(CLI::App* a) {
    a->add_option("--rows", rows, "array rows")->check(CLI::Range(1, 256));
    a->add_option("--cols", cols, "array columns")->check(CLI::Range(1, 256));
    a->add_option("--pitch-mm", pitch_mm, "module pitch")->check(CLI::PositiveNumber);
    a->add_option("--path", path, "rect:W,H | circle:R | waypoints:x,y;x,y[;closed] (modules)");
    a->add_option("--speed", speed, "path speed, m/s (the paper: 0.10)");
    a->add_flag("--open-loop", open_loop,
                "the paper's mode: the term follows the path, ball ignored");
    a->add_option("--amplitude", amplitude, "Gaussian amplitude, strokes (negative: a dip)")
        ->check(CLI::Range(-2.0, 2.0));
    a->add_option("--sigma", sigma, "Gaussian width, modules")->check(CLI::Range(0.3, 64.0));
    a->add_option("--kp", kp, "position gain, 1/s^2");
    a->add_option("--kd", kd, "velocity gain, 1/s");
    a->add_option("--latency", latency, "frame -> shape latency the term is placed ahead for, s");
  }
  ArrayGeometry geometry() const {
    ArrayGeometry g;
    g.rows = rows;
    g.cols = cols;
    g.pitch_m = pitch_mm * 1e-3;
    g.cover_m = g.pitch_m - 0.00125;
    return g;
  }
  TrackerParams tracker() const {
    TrackerParams p;
    p.open_loop = open_loop;
    p.control.amplitude = amplitude;
    p.control.sigma = sigma;
    p.control.kp = kp;
    p.control.kd = kd;
    p.control.latency_s = latency;
    return p;
  }
};

double pct(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(p * static_cast<double>(v.size() - 1))];
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"pinarray-tracker: closed-loop ball manipulation with one Gaussian RBF term"};
  app.require_subcommand(1);
  Common com;

  // run --------------------------------------------------------------------------------------
  auto* run = app.add_subcommand("run", "track a camera and publish RBF plans on LCM");
  com.add(run);
  std::string camera = "sim", calib, lcm_url, surface = "daemon", status_every;
  double duration = 0, fps = 60;
  bool quiet = false;
  run->add_option("--camera", camera,
                  "V4L2 device (/dev/video0 or 0), video file, image "
                  "sequence (img_%04d.png), or 'sim'");
  run->add_option("--calibration", calib,
                  "homography file (pinarray-tracker calibrate); "
                  "the sim camera calibrates itself when omitted");
  run->add_option("--lcm-url", lcm_url, "LCM provider (default: LCM_DEFAULT_URL or udpm ttl 0)");
  run->add_option("--surface", surface,
                  "sim camera only: 'daemon' = heights from "
                  "PINARRAY_ARRAY (pinarrayd --bus sim), 'local' = own "
                  "simulated modules fed by the plans on PINARRAY_PLAN")
      ->check(CLI::IsMember({"daemon", "local"}));
  run->add_option("--duration", duration, "stop after this many seconds (0: until Ctrl-C)");
  run->add_option("--fps", fps, "sim camera frame rate")->check(CLI::Range(1.0, 240.0));
  run->add_flag("--quiet", quiet, "no per-second status line");
  std::string prefix = "PINARRAY_";
  double expect_rms = 0;
  run->add_option("--expect-rms", expect_rms,
                  "sim camera: exit 3 if the true rms tracking "
                  "error (modules) is above this (tests)");
  run->add_option("--prefix", prefix, "LCM channel prefix (as pinarrayd --prefix)");

  // calibrate --------------------------------------------------------------------------------
  auto* cal = app.add_subcommand("calibrate", "make the pixel -> array homography file");
  com.add(cal);
  std::string img_pts, arr_pts, ball_frames, out = "tracker-calibration.yaml";
  bool cal_sim = false, cal_oblique = false;
  cal->add_option("--image-points", img_pts, "marked points in the image: u,v;u,v;u,v;u,v");
  cal->add_option("--array-points", arr_pts, "the same points on the array (modules): x,y;...")
      ->required();
  cal->add_option("--ball-frames", ball_frames,
                  "instead of --image-points: one image per "
                  "array point with the ball resting there "
                  "(a,b,c,d); calibrates the ball-centre plane");
  cal->add_flag("--sim", cal_sim, "calibrate the simulated camera (ball at the array points)");
  cal->add_flag("--oblique", cal_oblique, "with --sim: the oblique camera");
  cal->add_option("-o,--output", out, "calibration file (YAML)");

  // sim --------------------------------------------------------------------------------------
  auto* sim = app.add_subcommand("sim", "lock-step simulation: closed and open loop, plot");
  com.add(sim);
  std::string png = "tracker-paths.png", frames_dir;
  double loops = 1.0;
  bool oblique = false;
  sim->add_option("--png", png, "path plot");
  sim->add_option("--loops", loops, "path loops to run")->check(CLI::Range(0.1, 20.0));
  sim->add_flag("--oblique", oblique, "oblique camera instead of the top view");

  // latency ----------------------------------------------------------------------------------
  auto* lat = app.add_subcommand("latency", "frame -> plan on the bus latency (real time, LCM)");
  com.add(lat);
  int lat_frames = 600;
  std::string lat_channel = "PINARRAY_PLAN_LATENCY";
  lat->add_option("--frames", lat_frames, "frames to measure")->check(CLI::Range(10, 100000));
  lat->add_option("--channel", lat_channel, "plan channel (not PINARRAY_PLAN, so no daemon acts)");
  lat->add_option("--lcm-url", lcm_url, "LCM provider");
  std::string lat_to_bus;
  lat->add_option("--to-bus", lat_to_bus,
                  "channel prefix of a running pinarrayd: plans go to it, and its status "
                  "(first frame of each plan handed to the bus) gives frame -> bus latency");

  // render -----------------------------------------------------------------------------------
  auto* ren = app.add_subcommand("render", "write one simulated camera frame (PNG)");
  com.add(ren);
  std::string ren_out = "tracker-frame.png";
  double bx = 5.3, by = 9.6;
  bool ren_oblique = false;
  ren->add_option("-o,--output", ren_out, "PNG file");
  ren->add_option("--x", bx, "ball x (modules)");
  ren->add_option("--y", by, "ball y (modules)");
  ren->add_flag("--oblique", ren_oblique, "oblique camera");

  CLI11_PARSE(app, argc, argv);
  std::signal(SIGINT, [](int) { g_stop = true; });
  std::signal(SIGTERM, [](int) { g_stop = true; });
  const ArrayGeometry g = com.geometry();
  std::string err;

  if (*ren) {
    Renderer r(g, BallSpec{},
               ren_oblique ? CameraModel::oblique_view(g) : CameraModel::top_view(g));
    SceneState s;
    s.heights.assign(static_cast<size_t>(g.rows * g.cols), g.level);
    for (int y = 0; y < g.rows; ++y)
      for (int x = 0; x < g.cols; ++x) {
        double d2 = (x - bx) * (x - bx) + (y - by) * (y - by);
        s.heights[static_cast<size_t>(y * g.cols + x)] +=
            com.amplitude * std::exp(-d2 / (com.sigma * com.sigma));
      }
    s.ball_centre_m = {bx * g.pitch_m, by * g.pitch_m,
                       (g.level + com.amplitude) * g.stroke_m + 0.04};
    cv::RNG rng(1);
    RenderTruth t;
    if (!cv::imwrite(ren_out, r.render(s, Lighting{}, rng, &t))) {
      std::fprintf(stderr, "cannot write %s\n", ren_out.c_str());
      return 1;
    }
    std::printf("%s: ball image centre %.2f %.2f px, radius %.1f px\n", ren_out.c_str(),
                t.centre_px.x, t.centre_px.y, t.radius_px);
    return 0;
  }

  if (*cal) {
    std::vector<cv::Point2d> ap, ip;
    if (!parse_points(arr_pts, &ap, &err)) {
      std::fprintf(stderr, "--array-points: %s\n", err.c_str());
      return 2;
    }
    double rsum = 0;
    BallDetector det;
    if (cal_sim || !ball_frames.empty()) {
      std::vector<std::string> files;
      if (!cal_sim) {
        std::istringstream is(ball_frames);
        std::string f;
        while (std::getline(is, f, ',')) files.push_back(f);
        if (files.size() != ap.size()) {
          std::fprintf(stderr, "--ball-frames: %zu images for %zu array points\n", files.size(),
                       ap.size());
          return 2;
        }
      }
      Renderer r(g, BallSpec{},
                 cal_oblique ? CameraModel::oblique_view(g) : CameraModel::top_view(g));
      cv::RNG rng(1);
      for (size_t i = 0; i < ap.size(); ++i) {
        cv::Mat img;
        if (cal_sim) {
          SceneState s;
          s.heights.assign(static_cast<size_t>(g.rows * g.cols), g.level);
          s.ball_centre_m = {ap[i].x * g.pitch_m, ap[i].y * g.pitch_m, g.level * g.stroke_m + 0.04};
          img = r.render(s, Lighting{}, rng);
        } else {
          img = cv::imread(files[i], cv::IMREAD_COLOR);
          if (img.empty()) {
            std::fprintf(stderr, "cannot read %s\n", files[i].c_str());
            return 1;
          }
        }
        Detection d = det.detect(img);
        if (!d.found) {
          std::fprintf(stderr, "no ball in image %zu: %s\n", i, d.reject.c_str());
          return 1;
        }
        ip.push_back(d.centre);
        rsum += d.radius;
      }
    } else if (!parse_points(img_pts, &ip, &err)) {
      std::fprintf(stderr, "--image-points: %s\n", err.c_str());
      return 2;
    }
    auto c = Calibration::from_points(ip, ap, g.rows, g.cols, &err);
    if (!c) {
      std::fprintf(stderr, "calibration failed: %s\n", err.c_str());
      return 1;
    }
    if (rsum > 0) c->ball_radius_px = rsum / static_cast<double>(ip.size());
    if (!c->save(out, &err)) {
      std::fprintf(stderr, "%s\n", err.c_str());
      return 1;
    }
    std::printf("wrote %s (residual %.4f modules, ball radius %.1f px)\n", out.c_str(),
                c->residual_rms(), c->ball_radius_px);
    return 0;
  }

  if (*sim) {
    SimRunParams p;
    p.geometry = g;
    p.tracker = com.tracker();
    p.path = com.path;
    p.speed_mps = com.speed;
    p.loops = loops;
    p.oblique = oblique;
    p.max_time_s = 60 * loops + 10;
    p.tracker.open_loop = false;
    SimResult closed = run_sim(p);
    p.tracker.open_loop = true;
    SimResult open = run_sim(p);
    for (auto* r : {&closed, &open})
      if (!r->error.empty()) {
        std::fprintf(stderr, "%s\n", r->error.c_str());
        return 1;
      }
    for (auto [name, r] : {std::pair{"closed loop", &closed}, std::pair{"open loop", &open}})
      std::printf(
          "%-11s: rms error %.3f modules (%.1f mm), max %.3f; path deviation rms %.3f "
          "max %.3f; loops %.3f; fell off %s\n",
          name, r->rms_error, r->rms_error * g.pitch_m * 1e3, r->max_error, r->rms_path_dist,
          r->max_path_dist, r->loops_done, r->fell_off ? "yes" : "no");
    if (!plot_paths(
            png, g, closed.path_outline, {&closed, &open}, {"closed loop", "open loop"},
            std::to_string(g.rows) + "x" + std::to_string(g.cols) + " array, " + com.path)) {
      std::fprintf(stderr, "cannot write %s\n", png.c_str());
      return 1;
    }
    std::printf("plot: %s\n", png.c_str());
    return 0;
  }

  lcm::LCM lcm(lcm_url);
  if (!lcm.good()) {
    std::fprintf(stderr, "LCM init failed (%s)\n", lcm_url.empty() ? "default" : lcm_url.c_str());
    return 1;
  }
  auto path = parse_trajectory(com.path, g, com.speed, &err);
  if (!path) {
    std::fprintf(stderr, "--path: %s\n", err.c_str());
    return 2;
  }
  const BallSpec ball_spec;
  const Renderer renderer(g, ball_spec, CameraModel::top_view(g));

  if (*lat) {
    // Sim camera frames stamped with the wall clock when they are ready; the tracker publishes
    // each plan on a private channel; a second LCM instance (as the daemon would) receives it.
    LocalSurface surf(g);
    BallSim ball(g, ball_spec);
    ball.place(path->at(0).p);
    SimCamera camsrc(renderer, surf, ball, 3);
    camsrc.wall_clock = true;
    auto c = calibrate_with_ball(renderer, &err);
    if (!c) {
      std::fprintf(stderr, "%s\n", err.c_str());
      return 1;
    }
    std::mutex mu;
    std::vector<double> lat_ms;
    std::map<int64_t, int64_t> frame_of_plan;
    std::atomic<bool> rx_stop{false};
    lcm::LCM rx_lcm(lcm_url);
    struct Rx {
      std::mutex* mu;
      std::vector<double>* lat;
      std::map<int64_t, int64_t>* fop;
      void on(const lcm::ReceiveBuffer* rb, const std::string&, const pinarray::plan_t* p) {
        std::lock_guard<std::mutex> lk(*mu);
        auto it = fop->find(p->plan_id);
        if (it != fop->end())
          lat->push_back(static_cast<double>(rb->recv_utime - it->second) * 1e-3);
      }
    } rx{&mu, &lat_ms, &frame_of_plan};
    rx_lcm.subscribe(lat_channel, &Rx::on, &rx);
    // Through a real daemon: its status names the newest plan whose first frame went to the bus
    // and when; each plan is counted once.
    std::vector<double> bus_ms;
    struct BusRx {
      std::mutex* mu;
      std::vector<double>* lat;
      std::map<int64_t, int64_t>* fop;
      int64_t last = 0;
      void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::status_t* st) {
        std::lock_guard<std::mutex> lk(*mu);
        if (st->last_plan_id == last) return;
        last = st->last_plan_id;
        auto it = fop->find(st->last_plan_id);
        if (it != fop->end())
          lat->push_back(static_cast<double>(st->last_plan_first_frame_utime - it->second) * 1e-3);
      }
    } brx{&mu, &bus_ms, &frame_of_plan};
    if (!lat_to_bus.empty()) rx_lcm.subscribe(lat_to_bus + "STATUS", &BusRx::on, &brx);
    std::thread rxt([&] {
      while (!rx_stop) rx_lcm.handleTimeout(50);
    });
    struct RecordingSink : LcmPlanSink {
      using LcmPlanSink::LcmPlanSink;
      std::mutex* mu;
      std::map<int64_t, int64_t>* fop;
      int64_t frame_utime = 0;
      bool publish(const pinarray::plan_t& p) override {
        {
          std::lock_guard<std::mutex> lk(*mu);
          (*fop)[p.plan_id] = frame_utime;
        }
        return LcmPlanSink::publish(p);
      }
    } sink(lcm, lat_to_bus.empty() ? lat_channel : lat_to_bus + "PLAN",
           lat_to_bus.empty() ? lat_channel + "_STATUS" : lat_to_bus + "TRACKER_STATUS");
    sink.mu = &mu;
    sink.fop = &frame_of_plan;
    Tracker tr(*c, g, ball_spec, *path, com.tracker(), sink);
    std::vector<double> det_ms;
    auto next = std::chrono::steady_clock::now();
    for (int i = 0; i < lat_frames && !g_stop; ++i) {
      next += std::chrono::microseconds(static_cast<int64_t>(1e6 / 60));
      std::this_thread::sleep_until(next);
      surf.step(1.0 / 60);
      ball.step(1.0 / 60, surf.heights());
      Frame f;
      camsrc.read(&f);
      sink.frame_utime = f.utime;
      auto st = tr.process(f);
      det_ms.push_back(st.detect_ms);
      surf.submit(rbf_plan(tr.term(), 0, 0, g.rows, g.cols));
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    rx_stop = true;
    rxt.join();
    std::lock_guard<std::mutex> lk(mu);
    std::printf("frames %d, plans received %zu\n", lat_frames, lat_ms.size());
    std::printf("detection   ms: p50 %.3f p99 %.3f max %.3f\n", pct(det_ms, 0.5), pct(det_ms, 0.99),
                pct(det_ms, 1.0));
    if (lat_to_bus.empty()) {
      std::printf("frame->LCM  ms: p50 %.3f p99 %.3f max %.3f\n", pct(lat_ms, 0.5),
                  pct(lat_ms, 0.99), pct(lat_ms, 1.0));
      return lat_ms.size() >= static_cast<size_t>(lat_frames) * 9 / 10 ? 0 : 1;
    }
    std::printf(
        "frame->bus  ms: p50 %.3f p99 %.3f max %.3f over %zu plans sampled by the "
        "daemon's status\n",
        pct(bus_ms, 0.5), pct(bus_ms, 0.99), pct(bus_ms, 1.0), bus_ms.size());
    return bus_ms.size() >= 20 ? 0 : 1;
  }

  // run: real time ----------------------------------------------------------------------------
  std::unique_ptr<FrameSource> src;
  std::unique_ptr<LocalSurface> local;
  std::unique_ptr<ExternalSurface> external;
  std::unique_ptr<BallSim> ball;
  SimCamera* simcam = nullptr;
  Calibration calibration;
  struct ArrayRx {
    ExternalSurface* s;
    int64_t bad = 0;
    void on(const lcm::ReceiveBuffer*, const std::string&, const pinarray::array_state_t* m) {
      if (!s->on_array_state(*m)) ++bad;
    }
    LocalSurface* l = nullptr;
    void plan(const lcm::ReceiveBuffer*, const std::string&, const pinarray::plan_t* p) {
      if (l && p->source == "tracker") l->submit(*p);
    }
  } arx{nullptr};
  if (camera == "sim") {
    ball = std::make_unique<BallSim>(g, ball_spec);
    ball->place(path->at(0).p);
    const Surface* s = nullptr;
    if (surface == "daemon") {
      external = std::make_unique<ExternalSurface>(g);
      arx.s = external.get();
      lcm.subscribe(prefix + "ARRAY", &ArrayRx::on, &arx);
      s = external.get();
    } else {
      local = std::make_unique<LocalSurface>(g);
      arx.l = local.get();
      lcm.subscribe(prefix + "PLAN", &ArrayRx::plan, &arx);
      s = local.get();
    }
    auto sc = std::make_unique<SimCamera>(renderer, *s, *ball, 5);
    sc->wall_clock = true;
    simcam = sc.get();
    src = std::move(sc);
  } else {
    auto vc = std::make_unique<VideoCaptureSource>(camera);
    if (!vc->ok()) {
      std::fprintf(stderr, "camera: %s\n", vc->error().c_str());
      return 1;
    }
    src = std::move(vc);
  }
  if (!calib.empty()) {
    auto c = Calibration::load(calib, &err);
    if (!c) {
      std::fprintf(stderr, "%s\n", err.c_str());
      return 1;
    }
    calibration = *c;
  } else if (simcam) {
    auto c = calibrate_with_ball(renderer, &err);
    if (!c) {
      std::fprintf(stderr, "%s\n", err.c_str());
      return 1;
    }
    calibration = *c;
  } else {
    std::fprintf(stderr, "--calibration is required for a real camera\n");
    return 2;
  }
  LcmPlanSink sink(lcm, prefix + "PLAN", prefix + "TRACKER_STATUS");
  Tracker tr(calibration, g, ball_spec, *path, com.tracker(), sink);
  auto t_start = std::chrono::steady_clock::now(), next = t_start, last_print = t_start,
       last_step = t_start;
  int64_t frames = 0, seen = 0, err_n = 0, true_n = 0;
  double err_ss = 0, true_ss = 0;
  while (!g_stop) {
    if (duration > 0 &&
        std::chrono::steady_clock::now() - t_start > std::chrono::duration<double>(duration))
      break;
    while (lcm.handleTimeout(0) > 0) {
    }
    if (simcam) {
      next += std::chrono::microseconds(static_cast<int64_t>(1e6 / fps));
      std::this_thread::sleep_until(next);
      // The daemon's modules run on the wall clock, so the ball does too (a late frame on a
      // loaded machine means a longer step, not slower physics).
      auto now = std::chrono::steady_clock::now();
      double dt = std::min(0.05, std::chrono::duration<double>(now - last_step).count());
      last_step = now;
      if (local) local->step(dt);
      ball->step(dt, local ? local->heights() : external->heights());
    }
    Frame f;
    if (!src->read(&f)) {
      std::fprintf(stderr, "camera: %s\n", src->error().c_str());
      break;
    }
    auto st = tr.process(f);
    ++frames;
    seen += st.ball_seen;
    if (tr.running() && st.ball_seen && !com.open_loop) {
      err_ss += st.error * st.error;
      ++err_n;
    }
    if (ball && tr.running()) {
      // Simulation: the true ball against the reference (what the plot and tests measure).
      cv::Point2d e = ball->position() - cv::Point2d(st.target[0], st.target[1]);
      true_ss += e.dot(e);
      ++true_n;
    }
    auto now = std::chrono::steady_clock::now();
    if (!quiet && now - last_print > std::chrono::seconds(1)) {
      last_print = now;
      std::printf(
          "frame %lld state %d ball %.2f %.2f target %.2f %.2f err %.3f detect %.2f ms "
          "latency %.2f ms seen %lld/%lld%s\n",
          static_cast<long long>(f.index), st.state, st.ball[0], st.ball[1], st.target[0],
          st.target[1], st.error, st.detect_ms, st.latency_ms, static_cast<long long>(seen),
          static_cast<long long>(frames),
          external && external->messages() == 0 ? " (no array_state_t from the daemon yet)" : "");
      std::fflush(stdout);
    }
    if (ball && ball->off_array()) {
      std::fprintf(stderr, "the simulated ball rolled off the array\n");
      break;
    }
  }
  std::printf("frames %lld, ball seen %lld; estimated rms error %.3f modules over %lld frames",
              static_cast<long long>(frames), static_cast<long long>(seen),
              err_n ? std::sqrt(err_ss / static_cast<double>(err_n)) : 0.0,
              static_cast<long long>(err_n));
  if (true_n)
    std::printf("; true rms error %.3f modules", std::sqrt(true_ss / static_cast<double>(true_n)));
  std::printf("\n");
  if (ball && ball->off_array()) return 1;
  if (expect_rms > 0 &&
      (true_n == 0 || std::sqrt(true_ss / static_cast<double>(true_n)) > expect_rms)) {
    std::fprintf(stderr, "true rms error above --expect-rms %.3f (or the path never started)\n",
                 expect_rms);
    return 3;
  }
  return 0;
}
