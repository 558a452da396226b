// The C ABI between primgrasp-ompl-sys's two C++ halves:
// - the front (shim.cc), the cxx bridge's C++ side, linked into every binary; it needs no OMPL;
// - the back end (backend.cc), everything that calls OMPL, built as a shared library that the
//   front loads when the first planner is made, so that commands that never plan (segment,
//   detect, eval, …) and `import primgrasp` do not pay for loading OMPL (about 6 ms: the
//   dynamic linker resolving libompl's symbols at every process start).
// Only plain C types cross it: no exception, no C++ object, no Rust type.
#pragma once
#include <cstddef>
#include <cstdint>

// Bumped whenever a signature below changes; the front refuses a back end of another version.
#define PRIMGRASP_OMPL_ABI 1

// The planner statuses, in the order of the bridge's `Status` enum (shim.cc checks it).
#define PG_EXACT 0
#define PG_APPROXIMATE 1
#define PG_TIMEOUT 2
#define PG_INVALID_START 3
#define PG_INVALID_GOAL 4
#define PG_UNRECOGNIZED_GOAL 5
#define PG_CRASH 6

extern "C" {

// The Rust closures a planner calls, through the front's trampolines; `ctx` is the front's.
struct pg_callbacks {
  const void *ctx;
  bool (*is_valid)(const void *ctx, const double *q, std::size_t n);
  bool (*sample_goal)(const void *ctx, double *out, std::size_t n);
  double (*goal_distance)(const void *ctx, const double *q, std::size_t n);
};

// OMPL's console output, one message at a time (`text` is not NUL-terminated).
typedef void (*pg_log)(std::int32_t level, const char *text, std::size_t len);

struct pg_api {
  std::uint32_t abi;
  // A planner over [lower, upper] (n values each); null on failure, with the reason written to
  // `err` (NUL-terminated, at most `err_len` bytes).
  void *(*new_planner)(const double *lower, const double *upper, std::size_t n, double resolution,
                       pg_callbacks callbacks, char *err, std::size_t err_len);
  void (*free_planner)(void *p);
  void (*set_start)(void *p, const double *q);
  void (*add_goal_state)(void *p, const double *q);
  void (*set_goal_region)(void *p, double threshold, std::uint32_t max_samples);
  void (*set_range)(void *p, double range);
  void (*set_planner_seed)(void *p, std::uint64_t seed);
  std::uint8_t (*solve)(void *p, double seconds);  // a PG_ status
  bool (*simplify)(void *p, double seconds);
  std::size_t (*solution_len)(const void *p);         // states × dimensions
  void (*solution)(const void *p, double *out);       // solution_len values
  std::uint64_t (*validity_checks)(const void *p);
  bool (*set_seed)(std::uint32_t seed);
  std::uint32_t (*get_seed)();
  void (*route_log)(std::int32_t level, pg_log log);
};

// The back end's one exported symbol.
const pg_api *primgrasp_ompl_api();
}
