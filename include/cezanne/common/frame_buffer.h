// Full-frame buffers (render G-buffers, the painterly pass), backed by transparent huge pages where
// the kernel has them. At 1080p the pass holds some twenty buffers of 8 to 130 MB,
// and first touching a 4 KB page costs a fault (measured 24 us a page in a VM, or
// 2.8 s for the pass's half gigabyte): more than all the painting done on them.
// Advising 2 MB pages makes that 500 times fewer faults. A no-op where unsupported.
#pragma once

#include <cstddef>
#include <vector>

namespace cz {

// madvise(MADV_HUGEPAGE) on the 2 MB-aligned part of [data, data + bytes); small
// ranges are left alone. Call it before the memory is first written.
void adviseHugePages(const void* data, std::size_t bytes);

// v.resize(n, value), moving v first to fresh, advised storage when it must grow.
template <class T>
void resizeFrame(std::vector<T>& v, std::size_t n, const T& value = T{}) {
    if (v.capacity() < n) {
        std::vector<T> fresh;
        fresh.reserve(n);
        adviseHugePages(fresh.data(), n * sizeof(T));
        fresh.assign(v.begin(), v.end());
        v.swap(fresh);
    }
    v.resize(n, value);
}

// v.assign(n, value), on advised storage.
template <class T>
void assignFrame(std::vector<T>& v, std::size_t n, const T& value = T{}) {
    v.clear();
    resizeFrame(v, n, value);
}

// v.reserve(n), growing at least twice over (as push_back does) onto advised storage.
template <class T>
void reserveFrame(std::vector<T>& v, std::size_t n) {
    if (v.capacity() >= n) return;
    std::vector<T> fresh;
    const std::size_t want = n > 2 * v.capacity() ? n : 2 * v.capacity();
    fresh.reserve(want);
    adviseHugePages(fresh.data(), want * sizeof(T));
    for (T& x : v) fresh.push_back(std::move(x));
    v.swap(fresh);
}

// A copy of `from`, on advised storage.
template <class T>
std::vector<T> copyFrame(const std::vector<T>& from) {
    std::vector<T> v;
    v.reserve(from.size());
    adviseHugePages(v.data(), from.size() * sizeof(T));
    v.assign(from.begin(), from.end());
    return v;
}

}  // namespace cz
