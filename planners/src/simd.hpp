// PA_CLONES: compile a hot loop for several x86-64 SIMD levels, the best chosen at load time.
#pragma once

// GCC function multiversioning (target_clones; no FMA: it would change the rounding, and the
// plans must not depend on the machine; the AVX-512 clones have FMA, so the planners are built
// with -ffp-contract=off, planners/CMakeLists.txt). Only on x86-64: GCC 12 has no target_clones for
// the Pi's aarch64, where NEON is the baseline anyway. Not under sanitizers: they instrument the
// ifunc resolvers, which run before their runtime has started.
#if defined(__x86_64__) && !defined(__SANITIZE_ADDRESS__) && !defined(__SANITIZE_THREAD__)
#define PA_CLONES(...) __attribute__((target_clones(__VA_ARGS__)))
#else
#define PA_CLONES(...)
#endif
