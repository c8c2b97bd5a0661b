// pinarray-plan: plan a shape with one or more methods, report/plot the error curves, send the
// plan to the daemon over LCM, or serve shape requests.
#include <sys/wait.h>  // WEXITSTATUS
#include <unistd.h>    // getpid

#include <atomic>    // std::atomic
#include <chrono>    // std::chrono::steady_clock
#include <csignal>   // std::signal
#include <cstdio>    // std::fprintf
#include <cstdlib>   // std::getenv, std::system
#include <fstream>   // std::ofstream
#include <iostream>  // std::cout
#include <memory>    // std::unique_ptr, std::make_unique
#include <sstream>   // std::stringstream

#include <CLI/CLI.hpp>  // CLI::App

#include "pinarray/planners/mp.hpp"       // set_mp_threads
#include "pinarray/planners/plan_io.hpp"  // to_lcm, PlanService, PlanStreamer, plan_and_stream
#include "pinarray/planners/planner.hpp"  // plan, streams_frames
#include "pinarray/planners/report.hpp"   // report_json, report_table

namespace pp = pinarray::planners;

static std::atomic<bool> g_stop{false};

static bool is_named(const std::string& s) {
  for (const char* n : {"identity", "plane", "parabola", "checkers", "peak", "random"})
    if (s == n) return true;
  return false;
}

static bool parse_size(const std::string& s, int& rows, int& cols) {
  char x = 0;
  std::istringstream in(s);
  if (!(in >> rows >> x >> cols) || (x != 'x' && x != 'X') || !in.eof()) return false;
  return rows >= 1 && cols >= 1 && rows <= 256 && cols <= 256;
}

static std::string shell_quote(const std::string& s) {
  std::string o = "'";
  for (char c : s) o += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return o + "'";
}

int main(int argc, char** argv) {
  CLI::App app{"pinarray-plan: approximation terms for a pin array (paper eqs. 1, 3, 4, 6)"};
  std::string shape_arg = "parabola", size_arg, norm_arg = "paper", method_arg = "all",
              report = "table", plot_path, lcm_url, display_arg = "progressive";
  uint64_t seed = 1;
  pp::Options o;
  bool no_pursuit = false, send = false, serve = false;
  int64_t plan_id = 0;
  long max_requests = 0;
  double serve_seconds = 0;
  app.add_option("--shape", shape_arg,
                 "identity|plane|parabola|checkers|peak|random, or a CSV height map, or an image");
  app.add_option("--size", size_arg, "RxC array size (default 4x4; a CSV sets its own)");
  app.add_option("--seed", seed, "random shape seed");
  app.add_option("--normalization", norm_arg,
                 "paper: min..max -> -0.5..+0.5 stroke around the level; above: 0..+0.5; none")
      ->check(CLI::IsMember({"paper", "above", "none"}));
  app.add_option(
      "--method", method_arg,
      "comma list of sequential,dct1d,dct2d,mp,mp2d,omp,rbf,wave, or all (all but wave)");
  app.add_option("--terms", o.max_terms, "messages per method (0: the number of modules)")
      ->check(CLI::NonNegativeNumber);
  app.add_option("--target-error", o.target_error, "stop once the displayed error is <= this")
      ->check(CLI::NonNegativeNumber);
  app.add_flag("--no-pursuit", no_pursuit, "matching step only (no continuous refinement)");
  app.add_option("--wave-period", o.wave_period_s, "traveling wave period T, s");
  app.add_option("--t-msg", o.t_msg_s, "message period of the wave stream, s");
  app.add_option("--wave-amplitude", o.wave_amplitude, "traveling wave amplitude, strokes");
  app.add_option("--report", report, "json | table | none")
      ->check(CLI::IsMember({"json", "table", "none"}));
  app.add_option("--plot", plot_path, "write error vs messages for all methods to this PNG");
  app.add_flag("--send", send, "publish the plan (one method) to the daemon over LCM");
  app.add_option("--display", display_arg, "progressive | latched (with --send)")
      ->check(CLI::IsMember({"progressive", "latched"}));
  app.add_option("--plan-id", plan_id, "plan id for --send");
  app.add_option("--lcm-url", lcm_url, "LCM provider URL (default: LCM_DEFAULT_URL or LCM's own)");
  app.add_flag("--serve", serve, "service: plan every shape_request_t on PINARRAY_SHAPE");
  app.add_option("--max-requests", max_requests, "serve: stop after this many requests (0: never)");
  app.add_option("--serve-seconds", serve_seconds, "serve: stop after this long (0: never)");
  int threads = pp::mp_threads();
  app.add_option("--threads", threads,
                 "threads for a shape's first matching-pursuit correlations (default: the cores, "
                 "at most 4)")
      ->check(CLI::Range(1, 64));
  CLI11_PARSE(app, argc, argv);
  o.pursuit = !no_pursuit;
  pp::set_mp_threads(threads);

  if (serve) {
    lcm::LCM lcm(lcm_url);
    if (!lcm.good()) {
      std::fprintf(stderr, "pinarray-plan: LCM not available (%s)\n", lcm_url.c_str());
      return 1;
    }
    lcm::LCM acks(lcm_url);  // the daemons' stream receipts (lcm's handler runs the planner)
    pp::PlanService svc(lcm, pp::kPlanChannel, pp::kShapeChannel, acks.good() ? &acks : nullptr);
    std::signal(SIGINT, [](int) { g_stop = true; });
    std::signal(SIGTERM, [](int) { g_stop = true; });
    std::fprintf(stderr, "pinarray-plan: serving %s -> %s\n", pp::kShapeChannel, pp::kPlanChannel);
    const auto t0 = std::chrono::steady_clock::now();
    while (!g_stop) {
      lcm.handleTimeout(100);
      if (max_requests > 0 && svc.handled() + svc.rejected() >= max_requests) break;
      if (serve_seconds > 0 &&
          std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() >
              serve_seconds)
        break;
    }
    std::fprintf(stderr, "pinarray-plan: %ld planned, %ld rejected\n", svc.handled(),
                 svc.rejected());
    return 0;
  }

  std::vector<pp::Plan> plans;
  pp::Shape shape;
  const int8_t display = display_arg == "latched" ? pinarray::plan_t::DISPLAY_LATCHED
                                                  : pinarray::plan_t::DISPLAY_PROGRESSIVE;
  std::unique_ptr<lcm::LCM> stream_lcm;        // --send of a streamed method
  std::unique_ptr<pp::PlanStreamer> streamer;  // its parts (closed if planning fails)
  try {
    int rows = 4, cols = 4;
    const bool have_size = !size_arg.empty();
    if (have_size && !parse_size(size_arg, rows, cols))
      throw std::invalid_argument("--size must be RxC with 1..256 each, got '" + size_arg + "'");
    const pp::Normalization norm = pp::parse_normalization(norm_arg);
    Eigen::VectorXd z;
    if (is_named(shape_arg)) {
      z = pp::named_heights(shape_arg, rows, cols, seed);
    } else {
      std::ifstream probe(shape_arg);
      if (!probe)
        throw std::invalid_argument("'" + shape_arg +
                                    "' is neither a shape name nor a readable file");
      const std::string ext = shape_arg.size() > 4 ? shape_arg.substr(shape_arg.size() - 4) : "";
      if (ext == ".csv" || ext == ".txt") {
        int r = 0, c = 0;
        z = pp::load_csv(shape_arg, r, c);
        if (have_size && (r != rows || c != cols))
          throw std::invalid_argument("CSV is " + std::to_string(r) + "x" + std::to_string(c) +
                                      ", --size says " + size_arg);
        rows = r;
        cols = c;
      } else {
        z = pp::load_image(shape_arg, rows, cols);
      }
    }
    shape = pp::normalize(z, rows, cols, norm, shape_arg);
    std::vector<pp::Method> methods;
    if (method_arg == "all") {
      for (pp::Method m : pp::all_methods())
        if (m != pp::Method::Wave) methods.push_back(m);
    } else {
      std::stringstream ss(method_arg);
      std::string item;
      while (std::getline(ss, item, ',')) methods.push_back(pp::parse_method(item));
      if (methods.empty()) throw std::invalid_argument("no method given");
    }
    if (send && methods.size() != 1)
      throw std::invalid_argument("--send needs exactly one --method");
    if (send && pp::streams_frames(methods[0])) {
      // mp, mp2d, rbf: streamed while planned, so the daemon starts on the first frames
      // before the plan is done (the report follows once it is).
      stream_lcm = std::make_unique<lcm::LCM>(lcm_url);
      if (!stream_lcm->good()) throw std::runtime_error("LCM not available");
      streamer = std::make_unique<pp::PlanStreamer>(
          *stream_lcm, pp::kPlanChannel, plan_id, display,
          std::string("pinarray-plan ") + pp::method_name(methods[0]), shape.rows, shape.cols,
          stream_lcm.get());  // not handled elsewhere: the streamer reads receipts on it
      plans.push_back(pp::plan_and_stream(shape, methods[0], o, *streamer));
    } else {
      for (pp::Method m : methods) plans.push_back(pp::plan(shape, m, o));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pinarray-plan: %s\n", e.what());
    return 2;
  }

  const nlohmann::json rep = pp::report_json(shape, norm_arg, plans);
  if (report == "json") std::cout << rep.dump(1) << "\n";
  if (report == "table") std::cout << pp::report_table(shape, plans);

  if (!plot_path.empty()) {
    const char* py = std::getenv("PINARRAY_PYTHON");
    const char* script = std::getenv("PINARRAY_PLOT_SCRIPT");
    const std::string tmp = "/tmp/pinarray-plan-" + std::to_string(getpid()) + ".json";
    {
      std::ofstream f(tmp);
      f << rep.dump();
    }
    const std::string cmd = shell_quote(py ? py : PINARRAY_PYTHON_DEFAULT) + " " +
                            shell_quote(script ? script : PINARRAY_PLOT_SCRIPT_DEFAULT) + " " +
                            shell_quote(tmp) + " " + shell_quote(plot_path);
    const int st = std::system(cmd.c_str());
    std::remove(tmp.c_str());
    if (st != 0) {
      std::fprintf(stderr, "pinarray-plan: plotting failed (%s)\n", cmd.c_str());
      return 3;
    }
  }

  if (send && streamer) {
    std::fprintf(stderr,
                 "pinarray-plan: streamed plan %lld (%d frames in %d parts, %d sent again) on %s; "
                 "%s\n",
                 static_cast<long long>(plan_id), streamer->frames(), streamer->parts(),
                 streamer->resends(), pp::kPlanChannel,
                 streamer->confirmed() ? "every daemon that answered has all of it"
                                       : "no daemon acknowledged it (none running on this "
                                         "LCM URL, or an older pinarrayd)");
  } else if (send) {
    try {
      const pinarray::plan_t msg =
          pp::to_lcm(plans[0], plan_id, display,
                     std::string("pinarray-plan ") + pp::method_name(plans[0].method));
      lcm::LCM out(lcm_url);
      if (!out.good()) throw std::runtime_error("LCM not available");
      if (out.publish(pp::kPlanChannel, &msg) != 0) throw std::runtime_error("LCM publish failed");
      std::fprintf(stderr, "pinarray-plan: sent plan %lld (%d frames) on %s\n",
                   static_cast<long long>(plan_id), msg.num_items, pp::kPlanChannel);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "pinarray-plan: not sent: %s\n", e.what());
      return 4;
    }
  }
  return 0;
}
