// Writing an experiment's JSON report and drawing it with one of the repository's plot scripts.
#pragma once

#include <string>  // std::string

#include <nlohmann/json.hpp>  // nlohmann::json

namespace pinarray::experiments {

// s quoted for /bin/sh.
std::string shell_quote(const std::string& s);

// Writes j to json_path; then, if png_path is not empty, runs `python script json_path png_path`
// with $PINARRAY_PYTHON, or else the build's venv python. Returns "" or what went wrong.
std::string write_report(const nlohmann::json& j, const std::string& json_path,
                         const std::string& png_path, const std::string& script);

}  // namespace pinarray::experiments
