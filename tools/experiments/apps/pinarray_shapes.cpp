// pinarray-shapes: the paper's shape characterization (Fig. 5) on the simulated array.
#include <CLI/CLI.hpp>  // CLI::App, CLI11_PARSE

#include <cstdio>    // std::fprintf
#include <cstdlib>   // std::getenv
#include <iostream>  // std::cout
#include <string>    // std::string

#include "pinarray/experiments/report_file.hpp"  // write_report
#include "pinarray/experiments/shape_char.hpp"   // run_shape_characterization

using namespace pinarray::experiments;

int main(int argc, char** argv) {
  CLI::App app{"Shape characterization (paper Fig. 5): error vs messages, measured vs predicted"};
  ShapeOptions o;
  std::string report = "table", json_path, plot_path;
  bool quiet = false;
  app.add_option("--shapes", o.shapes, "identity plane parabola checkers peak random");
  app.add_option("--methods", o.methods, "sequential dct1d dct2d mp mp2d omp rbf");
  app.add_option("--rows", o.rows, "array rows")->check(CLI::Range(1, 256));
  app.add_option("--cols", o.cols, "array columns")->check(CLI::Range(1, 256));
  app.add_option("--max-terms", o.max_terms, "messages per shape (0: the planner's default)");
  app.add_option("--settle-s", o.settle_s, "settling time after each message before the scan");
  app.add_option("--normalization", o.normalization, "paper, above or none")
      ->check(CLI::IsMember({"paper", "above", "none"}));
  app.add_option("--seed", o.seed, "random shape and power-up positions");
  app.add_option("--report", report, "table or json on stdout")
      ->check(CLI::IsMember({"table", "json"}));
  app.add_option("--json", json_path, "also write the JSON report here");
  app.add_option("--plot", plot_path, "write a PNG (one panel per shape, like Fig. 5(c)-(h))");
  app.add_flag("-q,--quiet", quiet, "no progress on stderr");
  CLI11_PARSE(app, argc, argv);
  ShapeResult r;
  try {
    r = run_shape_characterization(o, [&](const std::string& what, int done, int total) {
      if (!quiet) std::fprintf(stderr, "[%3d/%3d] %s\n", done, total, what.c_str());
    });
  } catch (const std::exception& e) {
    std::fprintf(stderr, "pinarray-shapes: %s\n", e.what());
    return 1;
  }
  const nlohmann::json j = to_json(r);
  if (report == "json") {
    std::cout << j.dump(2) << "\n";
  } else {
    std::cout << to_table(r);
  }
  if (!json_path.empty() || !plot_path.empty()) {
    const char* sc = std::getenv("PINARRAY_SHAPES_PLOT_SCRIPT");
    const std::string err = write_report(j, json_path.empty() ? plot_path + ".json" : json_path,
                                         plot_path, sc ? sc : PINARRAY_SHAPES_PLOT_DEFAULT);
    if (!err.empty()) {
      std::fprintf(stderr, "pinarray-shapes: %s\n", err.c_str());
      return 1;
    }
  }
  return 0;
}
