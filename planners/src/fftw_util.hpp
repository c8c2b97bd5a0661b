// Internal: the one lock of FFTW's planner in the process (execution is thread safe, planning
// is not); every planner that makes FFTW plans takes it.
#pragma once

#include <mutex>  // std::mutex

namespace pinarray::planners::detail {

std::mutex& fftw_lock();

}  // namespace pinarray::planners::detail
