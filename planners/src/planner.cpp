// plan(): the one entry point, method names, and the curve helpers.
#include "pinarray/planners/planner.hpp"

#include <stdexcept>  // std::invalid_argument

#include "internal.hpp"  // plan_* per method

namespace pinarray::planners {

const char* method_name(Method m) {
  switch (m) {
    case Method::Sequential:
      return "sequential";
    case Method::Dct1d:
      return "dct1d";
    case Method::Dct2d:
      return "dct2d";
    case Method::Mp:
      return "mp";
    case Method::Mp2d:
      return "mp2d";
    case Method::Omp:
      return "omp";
    case Method::Rbf:
      return "rbf";
    case Method::Wave:
      return "wave";
  }
  return "?";
}

const std::vector<Method>& all_methods() {
  static const std::vector<Method> all{Method::Sequential, Method::Dct1d, Method::Dct2d,
                                       Method::Mp,         Method::Mp2d,  Method::Omp,
                                       Method::Rbf,        Method::Wave};
  return all;
}

Method parse_method(const std::string& name) {
  for (Method m : all_methods())
    if (name == method_name(m)) return m;
  throw std::invalid_argument("unknown method '" + name +
                              "' (sequential, dct1d, dct2d, mp, mp2d, omp, rbf, wave)");
}

const std::vector<const char*>& float_term_names(uint8_t kind) {
  static const std::vector<const char*> sp{"module", "value"}, d1{"t", "a"}, d2{"u", "v", "a"},
      g1{"a", "s", "p", "xi", "phi"}, g2{"a", "s", "px", "py", "kx", "ky", "phi"},
      rb{"a", "sigma", "dx", "dy"}, wv{"k", "a", "b"}, none{};
  switch (kind) {
    case PA_K_SETPOINT:
      return sp;
    case PA_K_T_DCT1D:
      return d1;
    case PA_K_T_DCT2D:
      return d2;
    case PA_K_T_GABOR1D:
      return g1;
    case PA_K_T_GABOR2D:
      return g2;
    case PA_K_T_RBF:
      return rb;
    case PA_K_T_WAVE:
      return wv;
    default:
      return none;
  }
}

int messages_to(const std::vector<double>& errors, double threshold) {
  for (size_t k = 0; k < errors.size(); ++k)
    if (errors[k] <= threshold + 1e-12) return static_cast<int>(k);
  return -1;
}

namespace detail {
void align_curves(Plan& p) {
  const size_t n = p.errors_quantized.size();
  if (p.errors.empty()) p.errors.push_back(1.0);
  while (p.errors.size() < n) p.errors.push_back(p.errors.back());
  if (p.errors.size() > n) p.errors.resize(n);
}
}  // namespace detail

bool streams_frames(Method m) {
  return m == Method::Mp || m == Method::Mp2d || m == Method::Rbf;
}

Plan plan(const Shape& shape, Method method, const Options& o) {
  if (shape.rows < 1 || shape.cols < 1 || shape.f.size() != shape.size())
    throw std::invalid_argument("shape size does not match rows x cols");
  if (shape.rows > 256 || shape.cols > 256)
    throw std::invalid_argument("array larger than 256 x 256");
  if (!shape.f.allFinite()) throw std::invalid_argument("shape contains NaN or infinite heights");
  if (o.max_terms < 0) throw std::invalid_argument("terms must be >= 0");
  if (o.target_error < 0) throw std::invalid_argument("target error must be >= 0");
  switch (method) {
    case Method::Sequential:
      return detail::plan_sequential(shape, o);
    case Method::Dct1d:
      return detail::plan_dct(shape, o, false);
    case Method::Dct2d:
      return detail::plan_dct(shape, o, true);
    case Method::Mp:
      return detail::plan_mp(shape, o);
    case Method::Mp2d:
      return detail::plan_mp2d(shape, o);
    case Method::Omp:
      return detail::plan_omp(shape, o);
    case Method::Rbf:
      return detail::plan_rbf(shape, o);
    case Method::Wave:
      return detail::plan_wave(shape, o);
  }
  throw std::invalid_argument("unknown method");
}

}  // namespace pinarray::planners
