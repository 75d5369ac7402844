#pragma once
/// A reader-writer lock for data that is read far more often than written (the
/// irradiance cache: about a hundred lookups per insert). std::shared_mutex keeps one
/// reader count that every lock_shared and unlock_shared writes, so on a multi-core
/// machine that cache line moves between cores on every lookup even when nobody writes.
/// Here each reader locks only its own slot (one shared_mutex per cache line, chosen by
/// thread), and a writer locks every slot in order: readers on different slots never
/// touch the same line. Hand-written because neither the standard library nor TBB has
/// this "big-reader" lock (tbb::spin_rw_mutex is also one word).
#include <array>
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <shared_mutex>

namespace rod {

class ShardedSharedMutex {
 public:
  static constexpr std::size_t kSlots = 16;

  /// Which slot the calling thread reads through (fixed per thread).
  static std::size_t my_slot() {
    static std::atomic<std::size_t> next{0};
    thread_local const std::size_t slot = next.fetch_add(1, std::memory_order_relaxed) % kSlots;
    return slot;
  }

  /// Shared lock of the calling thread's slot; returns true when it had to wait.
  bool lock_shared() {
    std::shared_mutex& m = m_slots[my_slot()].mutex;
    if (m.try_lock_shared()) return false;
    m.lock_shared();
    return true;
  }
  void unlock_shared() { m_slots[my_slot()].mutex.unlock_shared(); }

  /// Exclusive: every slot, in order (so two writers cannot deadlock); returns true when
  /// it had to wait for any.
  bool lock() {
    bool waited = false;
    for (Slot& s : m_slots) {
      if (!s.mutex.try_lock()) {
        waited = true;
        s.mutex.lock();
      }
    }
    return waited;
  }
  void unlock() {
    for (Slot& s : m_slots) s.mutex.unlock();
  }

  /// A per-slot counter on the reader's own cache line (statistics that readers bump).
  std::atomic<std::int64_t>& counter(std::size_t which) { return m_slots[my_slot()].counters[which]; }
  std::int64_t counter_total(std::size_t which) const {
    std::int64_t total = 0;
    for (const Slot& s : m_slots) total += s.counters[which].load(std::memory_order_relaxed);
    return total;
  }

  static constexpr std::size_t kCounters = 3;

 private:
  struct alignas(64) Slot {
    std::shared_mutex mutex;
    std::array<std::atomic<std::int64_t>, kCounters> counters{};
  };
  std::array<Slot, kSlots> m_slots;
};

/// RAII shared and exclusive guards for ShardedSharedMutex.
class SharedGuard {
 public:
  explicit SharedGuard(ShardedSharedMutex& m) : m_mutex(m) { m_mutex.lock_shared(); }
  ~SharedGuard() { m_mutex.unlock_shared(); }
  SharedGuard(const SharedGuard&) = delete;
  SharedGuard& operator=(const SharedGuard&) = delete;

 private:
  ShardedSharedMutex& m_mutex;
};

class ExclusiveGuard {
 public:
  explicit ExclusiveGuard(ShardedSharedMutex& m) : m_mutex(m) { m_mutex.lock(); }
  ~ExclusiveGuard() { m_mutex.unlock(); }
  ExclusiveGuard(const ExclusiveGuard&) = delete;
  ExclusiveGuard& operator=(const ExclusiveGuard&) = delete;

 private:
  ShardedSharedMutex& m_mutex;
};

}  // namespace rod
