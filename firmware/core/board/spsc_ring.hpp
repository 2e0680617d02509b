// Single-producer single-consumer ring, safe between one ISR and the main loop: SpscQueue
// of any trivially copyable element (the USB device's events), SpscRing of bytes.
// Why free-running 32-bit indices: full and empty stay distinct without a wasted slot, and
// each index has exactly one writer, so no lock is needed on a single-core Cortex-M.
#pragma once
#include <atomic>
#include <cstddef>
#include <cstdint>
#include <type_traits>

namespace uavarm::board {

template <typename T, size_t N>
class SpscQueue {
    static_assert(N >= 2 && (N & (N - 1)) == 0, "capacity must be a power of two");
    static_assert(N <= 0x8000u, "capacity must fit 16 bits comfortably");
    static_assert(std::is_trivially_copyable<T>::value, "elements are copied in and out");

public:
    static constexpr size_t kCapacity = N;

    size_t size() const {
        return static_cast<size_t>(head_.load(std::memory_order_acquire) -
                                   tail_.load(std::memory_order_acquire));
    }
    size_t space() const { return N - size(); }
    bool empty() const { return size() == 0; }

    // Producer side.
    bool push(const T& v) {
        const uint32_t h = head_.load(std::memory_order_relaxed);
        if (h - tail_.load(std::memory_order_acquire) >= N) return false;
        buf_[h & (N - 1)] = v;
        head_.store(h + 1, std::memory_order_release);
        return true;
    }
    size_t push(const T* data, size_t len) {
        const uint32_t h = head_.load(std::memory_order_relaxed);
        const size_t free_now = N - static_cast<size_t>(h - tail_.load(std::memory_order_acquire));
        const size_t n = len < free_now ? len : free_now;
        for (size_t i = 0; i < n; ++i) buf_[(h + i) & (N - 1)] = data[i];
        head_.store(h + static_cast<uint32_t>(n), std::memory_order_release);
        return n;
    }

    // Consumer side.
    bool pop(T& out) {
        const uint32_t t = tail_.load(std::memory_order_relaxed);
        if (head_.load(std::memory_order_acquire) == t) return false;
        out = buf_[t & (N - 1)];
        tail_.store(t + 1, std::memory_order_release);
        return true;
    }
    size_t pop(T* out, size_t max) {
        const uint32_t t = tail_.load(std::memory_order_relaxed);
        const size_t avail = static_cast<size_t>(head_.load(std::memory_order_acquire) - t);
        const size_t n = max < avail ? max : avail;
        for (size_t i = 0; i < n; ++i) out[i] = buf_[(t + i) & (N - 1)];
        tail_.store(t + static_cast<uint32_t>(n), std::memory_order_release);
        return n;
    }
    // Drops everything currently queued (consumer side only).
    void discard() { tail_.store(head_.load(std::memory_order_acquire), std::memory_order_release); }

private:
    T buf_[N] = {};
    std::atomic<uint32_t> head_{0};  // written only by the producer
    std::atomic<uint32_t> tail_{0};  // written only by the consumer
};

template <size_t N>
using SpscRing = SpscQueue<uint8_t, N>;

}  // namespace uavarm::board
