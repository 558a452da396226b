// The front of primgrasp-ompl-sys's C++ half (see shim.h). Loading the back end: its image (the
// bytes of libprimgrasp_ompl.so, which build.rs compiles against OMPL and the crate embeds) is
// written to an anonymous memory file and opened from there, so the binary needs no file beside
// it; where memory files cannot be executed (a kernel with memfd_noexec), from a temporary file,
// removed as soon as it is open. The dynamic linker then loads OMPL, Boost and their libraries,
// from the system, as it did when they were linked in.
#include "shim.h"
#include "backend.h"
#include "primgrasp-ompl-sys/src/lib.rs.h"

#include <dlfcn.h>
#include <sys/mman.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

namespace primgrasp_ompl {

static_assert(static_cast<std::uint8_t>(Status::Exact) == PG_EXACT, "Status order");
static_assert(static_cast<std::uint8_t>(Status::Approximate) == PG_APPROXIMATE, "Status order");
static_assert(static_cast<std::uint8_t>(Status::Timeout) == PG_TIMEOUT, "Status order");
static_assert(static_cast<std::uint8_t>(Status::InvalidStart) == PG_INVALID_START, "Status order");
static_assert(static_cast<std::uint8_t>(Status::InvalidGoal) == PG_INVALID_GOAL, "Status order");
static_assert(static_cast<std::uint8_t>(Status::UnrecognizedGoal) == PG_UNRECOGNIZED_GOAL, "Status order");
static_assert(static_cast<std::uint8_t>(Status::Crash) == PG_CRASH, "Status order");

namespace {

std::atomic<const pg_api *> loaded{nullptr};

const pg_api &api() {
  const pg_api *a = loaded.load(std::memory_order_acquire);
  // The Rust side loads the back end before any call that reaches here.
  if (!a) throw std::logic_error("the OMPL back end is not loaded");
  return *a;
}

bool write_all(int fd, const std::uint8_t *data, std::size_t len) {
  while (len > 0) {
    ssize_t n = ::write(fd, data, len);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    data += n;
    len -= static_cast<std::size_t>(n);
  }
  return true;
}

// Opens `image` from an anonymous memory file; null, with the reason in `why`, on failure.
void *open_from_memory(rust::Slice<const std::uint8_t> image, std::string &why) {
  int fd = ::memfd_create("libprimgrasp_ompl.so", MFD_CLOEXEC);
  if (fd < 0) {
    why = std::string("memfd_create: ") + std::strerror(errno);
    return nullptr;
  }
  void *h = nullptr;
  if (!write_all(fd, image.data(), image.size())) {
    why = std::string("writing the memory file: ") + std::strerror(errno);
  } else {
    std::string path = "/proc/self/fd/" + std::to_string(fd);
    h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) why = ::dlerror();
  }
  // Once open, the file stays open (close-on-exec): the dynamic linker knows the back end by
  // that path, and were the descriptor's number reused, another object opened the same way
  // from /proc/self/fd/N would be taken for it.
  if (!h) ::close(fd);
  return h;
}

// Opens `image` from a temporary file in $TMPDIR (else /tmp), removed once open.
void *open_from_file(rust::Slice<const std::uint8_t> image, std::string &why) {
  const char *dir = std::getenv("TMPDIR");
  std::string path = std::string(dir && *dir ? dir : "/tmp") + "/libprimgrasp_ompl.XXXXXX";
  int fd = ::mkstemp(&path[0]);
  if (fd < 0) {
    why = path + ": " + std::strerror(errno);
    return nullptr;
  }
  void *h = nullptr;
  if (!write_all(fd, image.data(), image.size())) {
    why = path + ": " + std::strerror(errno);
  } else {
    h = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!h) why = ::dlerror();
  }
  ::close(fd);
  ::unlink(path.c_str());
  return h;
}

// The trampolines the back end calls: `ctx` is the planner's Callbacks.
bool is_valid_of(const void *ctx, const double *q, std::size_t n) {
  return static_cast<const Callbacks *>(ctx)->is_valid(rust::Slice<const double>(q, n));
}
bool sample_goal_of(const void *ctx, double *out, std::size_t n) {
  return static_cast<const Callbacks *>(ctx)->sample_goal(rust::Slice<double>(out, n));
}
double goal_distance_of(const void *ctx, const double *q, std::size_t n) {
  return static_cast<const Callbacks *>(ctx)->goal_distance(rust::Slice<const double>(q, n));
}
void log_of(std::int32_t level, const char *text, std::size_t len) {
  ompl_log(level, rust::Str(text, len));
}

}  // namespace

namespace {

// Opens the back end from `image` (from memory unless `file_only`) and checks its entry point;
// throws the reason.
std::pair<void *, const pg_api *> open_backend(rust::Slice<const std::uint8_t> image, bool file_only) {
  std::string why_memory, why_file;
  void *h = file_only ? nullptr : open_from_memory(image, why_memory);
  if (!h) h = open_from_file(image, why_file);
  if (!h) {
    // The two attempts usually fail alike (a library OMPL needs is missing): say it once.
    auto reason = [](const std::string &m) {
      std::size_t k = m.find(": ");
      return k == std::string::npos ? m : m.substr(k);
    };
    std::string m = file_only ? why_file : why_memory;
    if (!file_only && !why_file.empty() && reason(why_file) != reason(why_memory))
      m += "; from a temporary file: " + why_file;
    throw std::runtime_error(m);
  }
  auto entry = reinterpret_cast<const pg_api *(*)()>(::dlsym(h, "primgrasp_ompl_api"));
  const pg_api *a = entry ? entry() : nullptr;
  if (!a || a->abi != PRIMGRASP_OMPL_ABI) {
    ::dlclose(h);
    throw std::runtime_error(a ? "the OMPL back end has ABI " + std::to_string(a->abi) + ", not " +
                                     std::to_string(PRIMGRASP_OMPL_ABI)
                               : std::string("the OMPL back end has no primgrasp_ompl_api"));
  }
  return {h, a};
}

}  // namespace

void load_backend(rust::Slice<const std::uint8_t> image) {
  if (loaded.load(std::memory_order_acquire)) return;
  loaded.store(open_backend(image, false).second, std::memory_order_release);
}

// From a temporary file only (a unique path), so that probing never leaves a memory file open.
void probe_backend(rust::Slice<const std::uint8_t> image) {
  ::dlclose(open_backend(image, true).first);
}

Planner::Planner(void *h, rust::Box<Callbacks> cb) : handle(h), callbacks(std::move(cb)) {}
Planner::~Planner() {
  if (handle) api().free_planner(handle);
}

std::unique_ptr<Planner> new_planner(rust::Slice<const double> lower, rust::Slice<const double> upper,
                                     double resolution, rust::Box<Callbacks> callbacks) {
  // A Box's heap allocation does not move when the Box does.
  pg_callbacks cb{&*callbacks, is_valid_of, sample_goal_of, goal_distance_of};
  char err[512] = {0};
  void *h = api().new_planner(lower.data(), upper.data(), lower.size(), resolution, cb, err, sizeof err);
  if (!h) throw std::runtime_error(err);
  return std::make_unique<Planner>(h, std::move(callbacks));
}

void set_start(Planner &p, rust::Slice<const double> q) { api().set_start(p.handle, q.data()); }
void add_goal_state(Planner &p, rust::Slice<const double> q) { api().add_goal_state(p.handle, q.data()); }
void set_goal_region(Planner &p, double threshold, std::uint32_t max_samples) {
  api().set_goal_region(p.handle, threshold, max_samples);
}
void set_range(Planner &p, double range) { api().set_range(p.handle, range); }
void set_planner_seed(Planner &p, std::uint64_t seed) { api().set_planner_seed(p.handle, seed); }
Status solve(Planner &p, double seconds) { return static_cast<Status>(api().solve(p.handle, seconds)); }
bool simplify(Planner &p, double seconds) { return api().simplify(p.handle, seconds); }

rust::Vec<double> solution(const Planner &p) {
  rust::Vec<double> out;
  std::size_t n = api().solution_len(p.handle);
  out.reserve(n);
  for (std::size_t i = 0; i < n; ++i) out.push_back(0.0);
  if (n > 0) api().solution(p.handle, out.data());
  return out;
}

std::uint64_t validity_checks(const Planner &p) { return api().validity_checks(p.handle); }
bool set_seed(std::uint32_t seed) { return api().set_seed(seed); }
std::uint32_t get_seed() { return api().get_seed(); }
void route_log(std::int32_t level) { api().route_log(level, log_of); }

}  // namespace primgrasp_ompl
