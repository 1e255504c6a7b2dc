// The limits that keep hostile or mistaken input from exhausting the machine: what
// a run may allocate, how many object copies and how large an input file it takes.
// Each is checked before the allocation it guards and refused with an InputError
// (exit 2); a scene raises them in its [limits] table (docs/limits.md).
#pragma once

#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <string>

namespace cz {

// Fixed limits, checked before anything is parsed (the scene cannot raise them).
inline constexpr std::size_t kMaxSceneFileBytes = 64u << 20;  // a scene file, 64 MiB
inline constexpr int kMaxNesting = 32;  // tables, arrays and dotted keys in a scene

// Memory estimates, bytes (measured on check, render and raster runs: about 1.1 KiB
// a copy and 170 bytes a triangle; the figures below leave a margin).
inline constexpr double kBytesPerPixel = 64.0;      // the G-buffer
inline constexpr double kBytesPerSample = 16.0;     // each sample of a pixel
inline constexpr double kBytesPerInstance = 1536.0; // Embree instance, BVH leaf, info
inline constexpr double kBytesPerTriangle = 200.0;  // mesh, its Embree copy and BVH
inline constexpr double kBytesPerTessellatedTriangle = 400.0;  // raster: vertex, triangle, bin

struct Limits {
    double maxMemoryBytes;               // default: half of the physical memory
    int64_t maxInstances = 1'000'000;    // object copies in all (repeat included)
    double maxFileBytes = 512.0 * (1 << 20);  // each mesh file and EXR input
    double maxTrianglesPerPixel = 16.0;  // raster: what --tol may add, a pixel (at least 1e5 in all)
    bool memoryRaised = false;           // max_memory_gb came from [limits]

    Limits();  // the defaults
};

// The machine's physical memory in bytes; 0 when unknown (then no memory limit).
double physicalMemoryBytes();

// "12.3 GiB", "850 MiB": a byte count for messages.
std::string formatBytes(double bytes);

// "max_memory_gb = 11.7 (half the physical memory; a scene may raise it in
// [limits])": where a limit came from, for the end of a refusal. `scene`: false
// where no scene is read (paint, compare), so no [limits] table to point to.
std::string memoryLimitText(const Limits& limits, bool scene = true);

// Sets the default memory limit of every Limits made after it, in bytes (tests and
// fuzzing: a limit that does not depend on the machine); 0 restores half of the
// physical memory.
void setDefaultMemoryLimit(double bytes);

// The refusal when `file` is larger than `maxBytes`: "FILE is 700 MiB, more than
// the limit of 512 MiB (max_file_mb ...)"; empty when it fits or cannot be sized
// (a missing file is left to its reader's own message).
std::string fileSizeRefusal(const std::filesystem::path& file, double maxBytes,
                            const std::string& limitName);

}  // namespace cz
