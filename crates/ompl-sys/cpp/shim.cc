// The C++ half of primgrasp-ompl-sys. Every Rust callback it calls catches panics on the Rust
// side, so no unwinding crosses this boundary; every OMPL exception is caught here and turned
// into a typed status.
#include "shim.h"
#include "primgrasp-ompl-sys/src/lib.rs.h"

#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <atomic>
#include <string>

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace primgrasp_ompl {

namespace {

void copy_out(const ob::State *s, std::size_t n, double *buf) {
  const auto *v = s->as<ob::RealVectorStateSpace::StateType>();
  for (std::size_t i = 0; i < n; ++i) buf[i] = v->values[i];
}

// A goal region whose samples, distance and membership come from Rust (a TSR + IK sampler).
class RustGoalRegion : public ob::GoalSampleableRegion {
 public:
  RustGoalRegion(const ob::SpaceInformationPtr &si, const Callbacks &cb, std::size_t n,
                 double threshold, unsigned int max_samples)
      : ob::GoalSampleableRegion(si), cb_(cb), n_(n), max_samples_(max_samples) {
    setThreshold(threshold);
  }
  void sampleGoal(ob::State *st) const override {
    std::vector<double> buf(n_, 0.0);
    auto *v = st->as<ob::RealVectorStateSpace::StateType>();
    if (cb_.sample_goal(rust::Slice<double>(buf.data(), n_))) {
      last_ = buf;
    } else if (!last_.empty()) {
      buf = last_;  // reuse the last goal; the Rust validity check still applies
    } else {
      drawn_ = max_samples_;  // nothing to give: stop asking (the zeros fail validity)
    }
    for (std::size_t i = 0; i < n_; ++i) v->values[i] = buf[i];
    ++drawn_;
  }
  unsigned int maxSampleCount() const override { return max_samples_; }
  bool couldSample() const override { return drawn_ < max_samples_; }
  double distanceGoal(const ob::State *st) const override {
    std::vector<double> buf(n_);
    copy_out(st, n_, buf.data());
    return cb_.goal_distance(rust::Slice<const double>(buf.data(), n_));
  }

 private:
  const Callbacks &cb_;
  std::size_t n_;
  unsigned int max_samples_;
  mutable unsigned int drawn_ = 0;
  mutable std::vector<double> last_;
};

// OMPL's random generators draw their seeds from one process-wide sequence, so a planner's
// result depends on every generator made before it. These three own a generator each (the
// planner's, the uniform state sampler's, the simplifier's) and take a local seed instead: a
// planner with the same seed and the same calls gives the same path in any thread and process.
class SeededSampler : public ob::RealVectorStateSampler {
 public:
  SeededSampler(const ob::StateSpace *space, std::uint32_t seed) : ob::RealVectorStateSampler(space) {
    rng_.setLocalSeed(seed);
  }
};

class SeededRrtConnect : public og::RRTConnect {
 public:
  using og::RRTConnect::RRTConnect;
  void reseed(std::uint32_t seed) { rng_.setLocalSeed(seed); }
};

class SeededSimplifier : public og::PathSimplifier {
 public:
  SeededSimplifier(const ob::SpaceInformationPtr &si, const ob::GoalPtr &goal, std::uint32_t seed)
      : og::PathSimplifier(si, goal) {
    rng_.setLocalSeed(seed);
  }
};

// SplitMix64's finaliser: well-spread 32-bit seeds from (seed, stream).
std::uint32_t mix(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return static_cast<std::uint32_t>((z ^ (z >> 31)) >> 32);
}

class RustLog : public ompl::msg::OutputHandler {
 public:
  void log(const std::string &text, ompl::msg::LogLevel level, const char *, int) override {
    ompl_log(static_cast<std::int32_t>(level), rust::Str(text.data(), text.size()));
  }
};

}  // namespace

struct Planner::Impl {
  Impl(rust::Slice<const double> lower, rust::Slice<const double> upper, double resolution,
          rust::Box<Callbacks> cb)
      : n(lower.size()), callbacks(std::move(cb)) {
    auto space = std::make_shared<ob::RealVectorStateSpace>(n);
    ob::RealVectorBounds b(n);
    for (std::size_t i = 0; i < n; ++i) {
      b.setLow(i, lower[i]);
      b.setHigh(i, upper[i]);
    }
    space->setBounds(b);
    // Every sampler the planner allocates (one per solve) is seeded from the planner's seed.
    space->setStateSamplerAllocator([this](const ob::StateSpace *s) -> ob::StateSamplerPtr {
      return std::make_shared<SeededSampler>(s, mix(seed, 2 * (++samplers)));
    });
    ss = std::make_shared<og::SimpleSetup>(space);
    const Callbacks *c = &*callbacks;
    std::size_t dim = n;
    ss->setStateValidityChecker([c, dim, this](const ob::State *s) {
      double buf[32];
      copy_out(s, dim, buf);
      checks.fetch_add(1, std::memory_order_relaxed);
      return c->is_valid(rust::Slice<const double>(buf, dim));
    });
    // Resolution as a fraction of the space's extent (OMPL's convention).
    ss->getSpaceInformation()->setStateValidityCheckingResolution(resolution / space->getMaximumExtent());
    rrt = std::make_shared<SeededRrtConnect>(ss->getSpaceInformation());
    ss->setPlanner(rrt);
  }

  std::size_t n;
  rust::Box<Callbacks> callbacks;
  std::shared_ptr<og::SimpleSetup> ss;
  std::shared_ptr<SeededRrtConnect> rrt;
  std::shared_ptr<ob::GoalStates> goals;
  std::atomic<std::uint64_t> checks{0};
  bool solved = false;
  std::uint64_t seed = 1;
  std::uint64_t samplers = 0;
  std::uint64_t solves = 0;
};

Planner::Planner(std::unique_ptr<Impl> i) : impl(std::move(i)) {}
Planner::~Planner() = default;

std::unique_ptr<Planner> new_planner(rust::Slice<const double> lower, rust::Slice<const double> upper,
                                     double resolution, rust::Box<Callbacks> callbacks) {
  return std::make_unique<Planner>(
      std::make_unique<Planner::Impl>(lower, upper, resolution, std::move(callbacks)));
}

void set_start(Planner &p, rust::Slice<const double> q) {
  ob::ScopedState<> s(p.impl->ss->getStateSpace());
  for (std::size_t i = 0; i < p.impl->n; ++i) s[i] = q[i];
  p.impl->ss->setStartState(s);
}

void add_goal_state(Planner &p, rust::Slice<const double> q) {
  if (!p.impl->goals) {
    p.impl->goals = std::make_shared<ob::GoalStates>(p.impl->ss->getSpaceInformation());
    p.impl->ss->setGoal(p.impl->goals);
  }
  ob::ScopedState<> s(p.impl->ss->getStateSpace());
  for (std::size_t i = 0; i < p.impl->n; ++i) s[i] = q[i];
  p.impl->goals->addState(s);
}

void set_goal_region(Planner &p, double threshold, std::uint32_t max_samples) {
  p.impl->goals.reset();
  p.impl->ss->setGoal(std::make_shared<RustGoalRegion>(p.impl->ss->getSpaceInformation(), *p.impl->callbacks, p.impl->n,
                                                 threshold, max_samples));
}

void set_range(Planner &p, double range) { p.impl->rrt->setRange(range); }

void set_planner_seed(Planner &p, std::uint64_t seed) {
  p.impl->seed = seed;
  p.impl->samplers = 0;
  p.impl->solves = 0;
}

Status solve(Planner &p, double seconds) {
  try {
    p.impl->ss->getPlanner()->clear();
    p.impl->rrt->reseed(mix(p.impl->seed, 2 * (++p.impl->solves) + 1));
    ob::PlannerStatus st = p.impl->ss->solve(seconds);
    p.impl->solved = bool(st);
    switch (ob::PlannerStatus::StatusType(st)) {
      case ob::PlannerStatus::EXACT_SOLUTION: return Status::Exact;
      case ob::PlannerStatus::APPROXIMATE_SOLUTION: return Status::Approximate;
      case ob::PlannerStatus::TIMEOUT: return Status::Timeout;
      case ob::PlannerStatus::INVALID_START: return Status::InvalidStart;
      case ob::PlannerStatus::INVALID_GOAL: return Status::InvalidGoal;
      case ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE: return Status::UnrecognizedGoal;
      default: return Status::Crash;
    }
  } catch (const std::exception &e) {
    ompl_log(3, rust::Str(e.what()));
    p.impl->solved = false;
    return Status::Crash;
  }
}

bool simplify(Planner &p, double seconds) {
  if (!p.impl->solved) return false;
  try {
    // SimpleSetup's own simplifier draws from the process-wide sequence: use a seeded one, as
    // SimpleSetup::simplifySolution does (a duration of 0 is simplifyMax).
    og::PathGeometric &path = p.impl->ss->getSolutionPath();
    SeededSimplifier psk(p.impl->ss->getSpaceInformation(), p.impl->ss->getProblemDefinition()->getGoal(),
                         mix(p.impl->seed, 0x5EED + 2 * p.impl->solves));
    if (seconds <= 0.0) {
      psk.simplifyMax(path);
    } else {
      psk.simplify(path, seconds);
    }
    return true;
  } catch (const std::exception &e) {
    ompl_log(3, rust::Str(e.what()));
    return false;
  }
}

rust::Vec<double> solution(const Planner &p) {
  rust::Vec<double> out;
  if (!p.impl->solved) return out;
  const og::PathGeometric &path = p.impl->ss->getSolutionPath();
  for (std::size_t k = 0; k < path.getStateCount(); ++k) {
    const auto *v = path.getState(k)->as<ob::RealVectorStateSpace::StateType>();
    for (std::size_t i = 0; i < p.impl->n; ++i) out.push_back(v->values[i]);
  }
  return out;
}

std::uint64_t validity_checks(const Planner &p) { return p.impl->checks.load(); }

bool set_seed(std::uint32_t seed) {
  ompl::RNG::setSeed(seed);
  return ompl::RNG::getSeed() == seed;
}

std::uint32_t get_seed() { return ompl::RNG::getSeed(); }

void route_log(std::int32_t level) {
  static RustLog handler;
  ompl::msg::useOutputHandler(&handler);
  ompl::msg::setLogLevel(static_cast<ompl::msg::LogLevel>(level));
}

}  // namespace primgrasp_ompl
