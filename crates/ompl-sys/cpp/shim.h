// The front of primgrasp-ompl-sys's C++ half: the cxx bridge's C++ side. It holds no OMPL code;
// it loads the OMPL back end (backend.cc, a shared library embedded in the Rust crate) at the
// first planner and forwards every call to it through backend.h's C ABI.
#pragma once
#include <cstdint>
#include <memory>
#include "rust/cxx.h"

namespace primgrasp_ompl {

struct Callbacks;
enum class Status : std::uint8_t;

// Complete for cxx (UniquePtr needs the destructor); the back end's planner stays opaque.
class Planner {
 public:
  Planner(void *handle, rust::Box<Callbacks> callbacks);
  ~Planner();
  Planner(const Planner &) = delete;
  Planner &operator=(const Planner &) = delete;
  void *handle;
  // The closures the back end's planner calls; dropped after it (members outlive ~Planner's body).
  rust::Box<Callbacks> callbacks;
};

// Loads the back end from `image` (once; later calls return at once); throws the reason.
void load_backend(rust::Slice<const std::uint8_t> image);
// Opens `image` from a temporary file, checks it as load_backend would, closes it; throws the
// reason.
void probe_backend(rust::Slice<const std::uint8_t> image);
std::unique_ptr<Planner> new_planner(rust::Slice<const double> lower, rust::Slice<const double> upper,
                                     double resolution, rust::Box<Callbacks> callbacks);
void set_start(Planner &p, rust::Slice<const double> q);
void add_goal_state(Planner &p, rust::Slice<const double> q);
void set_goal_region(Planner &p, double threshold, std::uint32_t max_samples);
void set_range(Planner &p, double range);
void set_planner_seed(Planner &p, std::uint64_t seed);
Status solve(Planner &p, double seconds);
bool simplify(Planner &p, double seconds);
rust::Vec<double> solution(const Planner &p);
std::uint64_t validity_checks(const Planner &p);
bool set_seed(std::uint32_t seed);
std::uint32_t get_seed();
void route_log(std::int32_t level);

}  // namespace primgrasp_ompl
