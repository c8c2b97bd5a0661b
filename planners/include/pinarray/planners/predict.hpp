// The displayed shape, computed with the modules' own fixed-point code (pa_eval per module).
#pragma once

#include <cstdint>  // int32_t
#include <memory>   // std::shared_ptr
#include <vector>   // std::vector

#include <Eigen/Core>  // Eigen::VectorXd

#include "pinarray/protocol.h"   // pa_msg
#include "pinarray/term_eval.h"  // pa_geom

namespace pinarray::planners {

// Every module's accumulator, updated exactly as pa_core does for terms and setpoints (node n+1
// is raster module n). What a module displays is level + accumulator (hu = 2^-16 stroke).
class Predictor {
 public:
  Predictor(int rows, int cols);
  int rows() const { return rows_; }
  int cols() const { return cols_; }
  int size() const { return rows_ * cols_; }
  const pa_geom& geom(int n) const { return (*geom_)[static_cast<size_t>(n)]; }
  const std::vector<int32_t>& acc() const { return acc_; }
  // Apply one frame (term: replace then add; SETPOINT: set). Other kinds change nothing.
  void apply(const pa_msg& m);
  // A term's contribution at modules [n0, n0 + len) of the raster (wrapping), in hu.
  void eval_range(const pa_msg& m, int n0, int len, std::vector<int32_t>& out) const;
  // The same over a rectangle [x0, x0 + w) x [y0, y0 + h) (clipped to the array), row major.
  void eval_rect(const pa_msg& m, int x0, int y0, int w, int h, std::vector<int32_t>& out) const;
  // Set module n's accumulator (a SETPOINT to a module beyond one bus's node ids).
  void set(int n, int32_t hu) { acc_[static_cast<size_t>(n)] = hu; }
  // Add a contribution computed by eval_range/eval_rect.
  void add_range(int n0, const std::vector<int32_t>& c);
  void add_rect(int x0, int y0, int w, int h, const std::vector<int32_t>& c);
  // Displayed heights relative to the level, strokes.
  Eigen::VectorXd shape() const;
  // ||f - displayed|| / ||f|| (0 for a zero f).
  double rel_error(const Eigen::VectorXd& f) const;

 private:
  int rows_, cols_;
  std::shared_ptr<const std::vector<pa_geom>> geom_;  // shared by every Predictor of the size
  std::vector<int32_t> acc_;
};

}  // namespace pinarray::planners
