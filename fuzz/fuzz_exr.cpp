// libFuzzer harness: EXR bytes through readRenderInput (the limits, readRender and
// the pixel checks paint and compare read their inputs with).
#include "cezanne/common/error.h"
#include "cezanne/common/limits.h"
#include "cezanne/image/render_input.h"

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <string>

namespace {
std::string path;  // one file, rewritten for each input (readRender takes a path)
}

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    cz::setDefaultMemoryLimit(256.0 * (1 << 20));
    const char* dir = std::getenv("TMPDIR");
    path = std::string(dir ? dir : "/tmp") + "/cezanne-fuzz-exr-" + std::to_string(getpid()) + ".exr";
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    // Only inputs that start as OpenEXR: for anything else readRender asks every
    // OpenImageIO format reader whether it knows the file (for its message), which
    // takes 10 to 30 s under the sanitizers (0.9 s in a release build) and teaches
    // the fuzzer nothing about EXR.
    if (size < 4 || data[0] != 0x76 || data[1] != 0x2f || data[2] != 0x31 || data[3] != 0x01)
        return 0;
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f) return 0;
    std::fwrite(data, 1, size, f);
    std::fclose(f);
    try {
        // compare's colour metrics load the OpenImageIO plugin, which this build
        // does not make: the harness stops at what paint and compare read.
        (void)cz::readRenderInput(path);
    } catch (const cz::InputError&) {
    }
    return 0;
}
