// The C++ half of primgrasp-ompl-sys: one planner object over OMPL's SimpleSetup.
#pragma once
#include <memory>
#include <vector>
#include "rust/cxx.h"

namespace primgrasp_ompl {

struct Callbacks;
enum class Status : std::uint8_t;

// Complete for cxx (UniquePtr needs the destructor); OMPL's types stay in the .cc file.
class Planner {
 public:
  struct Impl;
  explicit Planner(std::unique_ptr<Impl> impl);
  ~Planner();
  std::unique_ptr<Impl> impl;
};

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
