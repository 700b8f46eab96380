// A small parallel loop for per-photo work (decoding, drawing, PNG encoding)
// that dominates headfit's own stages besides the solvers.
#ifndef HEADFIT_CORE_PARALLEL_H_
#define HEADFIT_CORE_PARALLEL_H_

#include <functional>

namespace headfit {

// Runs body(i) for every i in [0, n) on up to `threads` threads (<= 0: one
// per core), each index at most once, in no fixed order. When a body throws,
// indices above it are skipped, those below it still run, and the exception
// of the lowest failing index is rethrown after all threads have stopped:
// the error a user sees is the one of the sequential loop, whatever the
// scheduling.
void ParallelFor(int n, int threads, const std::function<void(int)>& body);

}  // namespace headfit

#endif  // HEADFIT_CORE_PARALLEL_H_
