// libFuzzer harness: a scene file's bytes through parseScene and resolveScene. Bad
// input must end in InputError; anything else (a crash, a sanitizer report, another
// exception, a hang) is a bug.
#include "cezanne/common/limits.h"
#include "cezanne/scene/parse.h"
#include "cezanne/scene/resolve.h"

#include <cstddef>
#include <cstdint>
#include <string>

extern "C" int LLVMFuzzerInitialize(int*, char***) {
    // libFuzzer stops at 2 GiB; a scene may use what the estimate allows, so the
    // estimate's limit goes under it. [limits] may raise it: such inputs are skipped.
    cz::setDefaultMemoryLimit(256.0 * (1 << 20));
    return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    const std::string text(reinterpret_cast<const char*>(data), size);
    if (text.find("max_memory_gb") != std::string::npos) return 0;
    try {
        // Mesh paths resolve under a folder that does not exist: the harness reads
        // no file of the machine it runs on (the mesh harnesses cover the loaders).
        const cz::Scene scene = cz::parseScene(text, "fuzz.toml", "/nonexistent-cezanne-fuzz");
        const cz::ResolvedScene rs = cz::resolveScene(scene);
        (void)rs;
    } catch (const cz::InputError&) {
    }
    return 0;
}
