// libcstr_alloc_count.so, used as LD_PRELOAD by scripts/bench_latency.sh: counts heap allocations
// (malloc, calloc, realloc, aligned variants) of the process's main thread, which is the one
// loop thread of cstr-plant and cstr-controller, and of all threads together; prints both to
// stderr at exit. Running N and 2N samples and subtracting gives the allocations per sample with
// start-up and shutdown cancelled out. Not linked into anything; never used in production.
#include <dlfcn.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <cstddef>
#include <cstdio>
#include <cstring>

namespace {

using MallocFn = void* (*)(size_t);
using CallocFn = void* (*)(size_t, size_t);
using ReallocFn = void* (*)(void*, size_t);
using MemalignFn = int (*)(void**, size_t, size_t);
using AlignedAllocFn = void* (*)(size_t, size_t);
using FreeFn = void (*)(void*);

MallocFn real_malloc = nullptr;
CallocFn real_calloc = nullptr;
ReallocFn real_realloc = nullptr;
MemalignFn real_posix_memalign = nullptr;
AlignedAllocFn real_aligned_alloc = nullptr;
FreeFn real_free = nullptr;

std::atomic<unsigned long> g_all{0};
std::atomic<unsigned long> g_main{0};
// initial-exec: a preloaded library's TLS is static, and the general model could call malloc.
__attribute__((tls_model("initial-exec"))) thread_local int t_is_main = -1;

// dlsym may allocate (dlerror's buffer) before the real functions are known: serve those few
// requests from a static arena that is never freed.
alignas(std::max_align_t) char g_boot[4096];
size_t g_boot_used = 0;
bool g_resolving = false;

void* bootAlloc(size_t n) {
  n = (n + alignof(std::max_align_t) - 1) & ~(alignof(std::max_align_t) - 1);
  if (g_boot_used + n > sizeof g_boot) return nullptr;
  void* p = g_boot + g_boot_used;
  g_boot_used += n;
  return p;
}
bool isBoot(const void* p) { return p >= g_boot && p < g_boot + sizeof g_boot; }

void resolve() {
  if (real_malloc != nullptr || g_resolving) return;
  g_resolving = true;
  real_calloc = reinterpret_cast<CallocFn>(dlsym(RTLD_NEXT, "calloc"));
  real_realloc = reinterpret_cast<ReallocFn>(dlsym(RTLD_NEXT, "realloc"));
  real_posix_memalign = reinterpret_cast<MemalignFn>(dlsym(RTLD_NEXT, "posix_memalign"));
  real_aligned_alloc = reinterpret_cast<AlignedAllocFn>(dlsym(RTLD_NEXT, "aligned_alloc"));
  real_free = reinterpret_cast<FreeFn>(dlsym(RTLD_NEXT, "free"));
  real_malloc = reinterpret_cast<MallocFn>(dlsym(RTLD_NEXT, "malloc"));
  g_resolving = false;
}

void count() {
  g_all.fetch_add(1, std::memory_order_relaxed);
  if (t_is_main < 0) t_is_main = static_cast<pid_t>(syscall(SYS_gettid)) == getpid() ? 1 : 0;
  if (t_is_main == 1) g_main.fetch_add(1, std::memory_order_relaxed);
}

__attribute__((destructor)) void report() {
  char line[160];
  const int n =
      std::snprintf(line, sizeof line, "alloc-count: main-thread %lu all-threads %lu\n", g_main.load(), g_all.load());
  if (n > 0) [[maybe_unused]]
    auto w = write(2, line, static_cast<size_t>(n));
}

}  // namespace

extern "C" {

void* malloc(size_t n) {
  resolve();
  if (real_malloc == nullptr) return bootAlloc(n);
  count();
  return real_malloc(n);
}

void* calloc(size_t k, size_t n) {
  resolve();
  if (real_calloc == nullptr) {
    void* p = bootAlloc(k * n);
    if (p) std::memset(p, 0, k * n);
    return p;
  }
  count();
  return real_calloc(k, n);
}

void* realloc(void* p, size_t n) {
  resolve();
  if (isBoot(p)) {  // never happens in practice; move the boot block to the real heap
    void* q = malloc(n);
    if (q) std::memcpy(q, p, n);
    return q;
  }
  count();
  return real_realloc(p, n);
}

int posix_memalign(void** out, size_t align, size_t n) {
  resolve();
  count();
  return real_posix_memalign(out, align, n);
}

void* aligned_alloc(size_t align, size_t n) {
  resolve();
  count();
  return real_aligned_alloc(align, n);
}

void free(void* p) {
  if (p == nullptr || isBoot(p)) return;
  resolve();
  if (real_free != nullptr) real_free(p);  // null only while dlsym itself runs: leak that block
}

}  // extern "C"
