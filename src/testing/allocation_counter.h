// For tests only: every C++ allocation of the test binary that includes this header, counted.
// It replaces the global operator new and delete (plain, sized and nothrow), so include it from
// exactly one source file of a binary. Under ThreadSanitizer, whose runtime defines these
// operators itself and cannot share them, nothing is replaced and kCountsAllocations is false:
// a test that needs the count skips (GTEST_SKIP) there.
#pragma once

#include <atomic>
#include <cstdlib>
#include <new>

#if defined(__has_feature)
#if __has_feature(thread_sanitizer)
#define PGVAR_NO_ALLOCATION_COUNTER 1
#endif
#endif
#if defined(__SANITIZE_THREAD__)
#define PGVAR_NO_ALLOCATION_COUNTER 1
#endif

namespace pgvar_test {
inline std::atomic<long> g_news{0};
#ifdef PGVAR_NO_ALLOCATION_COUNTER
inline constexpr bool kCountsAllocations = false;
#else
inline constexpr bool kCountsAllocations = true;
#endif
}  // namespace pgvar_test

#ifndef PGVAR_NO_ALLOCATION_COUNTER
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void* operator new(std::size_t size) {
  pgvar_test::g_news.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
// The nothrow pair too (std::stable_sort's buffer): the standard's default nothrow new calls the
// replaced one above, but a sanitizer's runtime brings its own, whose memory then reached the
// std::free above (ASan: alloc-dealloc-mismatch), and whose allocations went uncounted.
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  pgvar_test::g_news.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size == 0 ? 1 : size);
}
void operator delete(void* p, const std::nothrow_t&) noexcept { std::free(p); }
#pragma GCC diagnostic pop
#endif
