// A small process-wide fork-join pool: a matching pursuit's correlation blocks of one residual,
// spread over the cores so a new shape's first term is ready sooner.
#pragma once

#include <functional>  // std::function

namespace pinarray::planners::detail {

// Runs task(i) for every i in [0, n), on up to fork_join_threads() threads of which the caller is
// one, and returns when all have run. Tasks are taken in index order as threads come free (put
// the longest first). Concurrent callers do not wait for each other: while one run is in progress
// another caller runs its tasks itself, in order, and so does a fork_join called from a task.
// A task must not throw.
void fork_join(int n, const std::function<void(int)>& task);

// Threads fork_join uses (caller included); 1 = everything on the caller. Default: the cores,
// at most 4.
int fork_join_threads();
void set_fork_join_threads(int n);

}  // namespace pinarray::planners::detail
