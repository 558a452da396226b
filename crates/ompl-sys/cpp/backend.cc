// The OMPL back end of primgrasp-ompl-sys: one planner object over OMPL's SimpleSetup, behind
// the C ABI of backend.h. Built as a shared library (build.rs) that the front (shim.cc) loads
// with the first planner. Every OMPL exception is caught here and turned into a status or an
// error text; the callbacks it calls catch panics on the Rust side, so nothing unwinds across.
#include "backend.h"

#include <ompl/base/goals/GoalSampleableRegion.h>
#include <ompl/base/goals/GoalStates.h>
#include <ompl/base/spaces/RealVectorStateSpace.h>
#include <ompl/geometric/PathSimplifier.h>
#include <ompl/geometric/SimpleSetup.h>
#include <ompl/geometric/planners/rrt/RRTConnect.h>
#include <ompl/util/Console.h>
#include <ompl/util/RandomNumbers.h>

#include <atomic>
#include <cstdio>
#include <exception>
#include <string>
#include <vector>

namespace ob = ompl::base;
namespace og = ompl::geometric;

namespace {

void copy_out(const ob::State *s, std::size_t n, double *buf) {
  const auto *v = s->as<ob::RealVectorStateSpace::StateType>();
  for (std::size_t i = 0; i < n; ++i) buf[i] = v->values[i];
}

// A goal region whose samples, distance and membership come from Rust (a TSR + IK sampler).
class RustGoalRegion : public ob::GoalSampleableRegion {
 public:
  RustGoalRegion(const ob::SpaceInformationPtr &si, const pg_callbacks &cb, std::size_t n,
                 double threshold, unsigned int max_samples)
      : ob::GoalSampleableRegion(si), cb_(cb), n_(n), max_samples_(max_samples) {
    setThreshold(threshold);
  }
  void sampleGoal(ob::State *st) const override {
    std::vector<double> buf(n_, 0.0);
    auto *v = st->as<ob::RealVectorStateSpace::StateType>();
    if (cb_.sample_goal(cb_.ctx, buf.data(), n_)) {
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
    return cb_.goal_distance(cb_.ctx, buf.data(), n_);
  }

 private:
  pg_callbacks cb_;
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

std::atomic<pg_log> log_to{nullptr};

void log_text(std::int32_t level, const char *text, std::size_t len) {
  if (pg_log f = log_to.load()) f(level, text, len);
}

class RustLog : public ompl::msg::OutputHandler {
 public:
  void log(const std::string &text, ompl::msg::LogLevel level, const char *, int) override {
    log_text(static_cast<std::int32_t>(level), text.data(), text.size());
  }
};

struct Planner {
  Planner(const double *lower, const double *upper, std::size_t dim, double resolution,
          pg_callbacks cb)
      : n(dim), callbacks(cb) {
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
    ss->setStateValidityChecker([this](const ob::State *s) {
      double buf[32];
      copy_out(s, n, buf);
      checks.fetch_add(1, std::memory_order_relaxed);
      return callbacks.is_valid(callbacks.ctx, buf, n);
    });
    // Resolution as a fraction of the space's extent (OMPL's convention).
    ss->getSpaceInformation()->setStateValidityCheckingResolution(resolution / space->getMaximumExtent());
    rrt = std::make_shared<SeededRrtConnect>(ss->getSpaceInformation());
    ss->setPlanner(rrt);
  }

  std::size_t n;
  pg_callbacks callbacks;
  std::shared_ptr<og::SimpleSetup> ss;
  std::shared_ptr<SeededRrtConnect> rrt;
  std::shared_ptr<ob::GoalStates> goals;
  std::atomic<std::uint64_t> checks{0};
  bool solved = false;
  std::uint64_t seed = 1;
  std::uint64_t samplers = 0;
  std::uint64_t solves = 0;
};

Planner &of(void *p) { return *static_cast<Planner *>(p); }
const Planner &of(const void *p) { return *static_cast<const Planner *>(p); }

void *new_planner(const double *lower, const double *upper, std::size_t n, double resolution,
                  pg_callbacks callbacks, char *err, std::size_t err_len) {
  try {
    return new Planner(lower, upper, n, resolution, callbacks);
  } catch (const std::exception &e) {
    if (err_len > 0) std::snprintf(err, err_len, "OMPL: %s", e.what());
    return nullptr;
  }
}

void free_planner(void *p) { delete static_cast<Planner *>(p); }

void set_start(void *pp, const double *q) {
  Planner &p = of(pp);
  ob::ScopedState<> s(p.ss->getStateSpace());
  for (std::size_t i = 0; i < p.n; ++i) s[i] = q[i];
  p.ss->setStartState(s);
}

void add_goal_state(void *pp, const double *q) {
  Planner &p = of(pp);
  if (!p.goals) {
    p.goals = std::make_shared<ob::GoalStates>(p.ss->getSpaceInformation());
    p.ss->setGoal(p.goals);
  }
  ob::ScopedState<> s(p.ss->getStateSpace());
  for (std::size_t i = 0; i < p.n; ++i) s[i] = q[i];
  p.goals->addState(s);
}

void set_goal_region(void *pp, double threshold, std::uint32_t max_samples) {
  Planner &p = of(pp);
  p.goals.reset();
  p.ss->setGoal(std::make_shared<RustGoalRegion>(p.ss->getSpaceInformation(), p.callbacks, p.n,
                                                 threshold, max_samples));
}

void set_range(void *p, double range) { of(p).rrt->setRange(range); }

void set_planner_seed(void *pp, std::uint64_t seed) {
  Planner &p = of(pp);
  p.seed = seed;
  p.samplers = 0;
  p.solves = 0;
}

std::uint8_t solve(void *pp, double seconds) {
  Planner &p = of(pp);
  try {
    p.ss->getPlanner()->clear();
    p.rrt->reseed(mix(p.seed, 2 * (++p.solves) + 1));
    ob::PlannerStatus st = p.ss->solve(seconds);
    p.solved = bool(st);
    switch (ob::PlannerStatus::StatusType(st)) {
      case ob::PlannerStatus::EXACT_SOLUTION: return PG_EXACT;
      case ob::PlannerStatus::APPROXIMATE_SOLUTION: return PG_APPROXIMATE;
      case ob::PlannerStatus::TIMEOUT: return PG_TIMEOUT;
      case ob::PlannerStatus::INVALID_START: return PG_INVALID_START;
      case ob::PlannerStatus::INVALID_GOAL: return PG_INVALID_GOAL;
      case ob::PlannerStatus::UNRECOGNIZED_GOAL_TYPE: return PG_UNRECOGNIZED_GOAL;
      default: return PG_CRASH;
    }
  } catch (const std::exception &e) {
    std::string m = e.what();
    log_text(3, m.data(), m.size());
    p.solved = false;
    return PG_CRASH;
  }
}

bool simplify(void *pp, double seconds) {
  Planner &p = of(pp);
  if (!p.solved) return false;
  try {
    // SimpleSetup's own simplifier draws from the process-wide sequence: use a seeded one, as
    // SimpleSetup::simplifySolution does (a duration of 0 is simplifyMax).
    og::PathGeometric &path = p.ss->getSolutionPath();
    SeededSimplifier psk(p.ss->getSpaceInformation(), p.ss->getProblemDefinition()->getGoal(),
                         mix(p.seed, 0x5EED + 2 * p.solves));
    if (seconds <= 0.0) {
      psk.simplifyMax(path);
    } else {
      psk.simplify(path, seconds);
    }
    return true;
  } catch (const std::exception &e) {
    std::string m = e.what();
    log_text(3, m.data(), m.size());
    return false;
  }
}

std::size_t solution_len(const void *pp) {
  const Planner &p = of(pp);
  if (!p.solved) return 0;
  return p.ss->getSolutionPath().getStateCount() * p.n;
}

void solution(const void *pp, double *out) {
  const Planner &p = of(pp);
  if (!p.solved) return;
  const og::PathGeometric &path = p.ss->getSolutionPath();
  for (std::size_t k = 0; k < path.getStateCount(); ++k) copy_out(path.getState(k), p.n, out + k * p.n);
}

std::uint64_t validity_checks(const void *p) { return of(p).checks.load(); }

bool set_seed(std::uint32_t seed) {
  ompl::RNG::setSeed(seed);
  return ompl::RNG::getSeed() == seed;
}

std::uint32_t get_seed() { return ompl::RNG::getSeed(); }

void route_log(std::int32_t level, pg_log log) {
  static RustLog handler;
  log_to.store(log);
  ompl::msg::useOutputHandler(&handler);
  ompl::msg::setLogLevel(static_cast<ompl::msg::LogLevel>(level));
}

const pg_api API = {
    PRIMGRASP_OMPL_ABI, new_planner,  free_planner, set_start,       add_goal_state,
    set_goal_region,    set_range,    set_planner_seed, solve,       simplify,
    solution_len,       solution,     validity_checks, set_seed,     get_seed,
    route_log,
};

}  // namespace

extern "C" __attribute__((visibility("default"))) const pg_api *primgrasp_ompl_api() { return &API; }
