// write_report: a JSON report on disk and, on request, its PNG drawn by a matplotlib script.
#include "pinarray/experiments/report_file.hpp"

#include <cstdlib>  // std::getenv, std::system
#include <fstream>  // std::ofstream

namespace pinarray::experiments {

std::string shell_quote(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

std::string write_report(const nlohmann::json& j, const std::string& json_path,
                         const std::string& png_path, const std::string& script) {
  {
    std::ofstream f(json_path);
    f << j.dump(2) << "\n";
    f.close();
    if (!f) return "cannot write " + json_path;
  }
  if (png_path.empty()) return "";
  const char* py = std::getenv("PINARRAY_PYTHON");
  const std::string cmd = shell_quote(py ? py : PINARRAY_PYTHON_DEFAULT) + " " +
                          shell_quote(script) + " " + shell_quote(json_path) + " " +
                          shell_quote(png_path);
  if (std::system(cmd.c_str()) != 0) return "plotting failed: " + cmd;
  return "";
}

}  // namespace pinarray::experiments
