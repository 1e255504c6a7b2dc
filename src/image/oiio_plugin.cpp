// Finding and loading libcezanne_oiio.so (next to the executable) on first use.
#include "cezanne/image/oiio_plugin.h"

#include "cezanne/common/error.h"

#include <atomic>
#include <cstdlib>
#include <filesystem>
#include <mutex>

#include <dlfcn.h>

namespace cz {

namespace {

std::atomic<const OiioApi*> gApi{nullptr};

std::filesystem::path pluginPath() {
    if (const char* env = std::getenv("CEZANNE_OIIO_PLUGIN"); env && *env) return env;
    std::error_code ec;
    const std::filesystem::path exe = std::filesystem::read_symlink("/proc/self/exe", ec);
    if (ec) return kOiioPluginFile;  // the loader's search path, then
    return exe.parent_path() / kOiioPluginFile;
}

const OiioApi* load() {
    const std::filesystem::path path = pluginPath();
    void* handle = ::dlopen(path.c_str(), RTLD_NOW | RTLD_LOCAL);
    if (!handle) {
        const char* why = ::dlerror();
        throw RenderError("cannot load the OpenImageIO plugin '" + path.string() +
                          "' (compare, paint and textures need it; it is built beside the cezanne executable): " + (why ? why : "unknown error"));
    }
    auto entry = reinterpret_cast<OiioEntry>(::dlsym(handle, kOiioEntry));
    const OiioApi* api = entry ? entry() : nullptr;
    if (!api || api->version != kOiioApiVersion)
        throw RenderError("the OpenImageIO plugin '" + path.string() +
                          "' is not this cezanne's (rebuild it)");
    return api;  // never unloaded: OIIO keeps threads and state
}

}  // namespace

const OiioApi& oiio() {
    static std::mutex m;
    if (const OiioApi* api = gApi.load()) return *api;
    std::lock_guard<std::mutex> lock(m);
    if (!gApi.load()) gApi.store(load());
    return *gApi.load();
}

bool oiioLoaded() { return gApi.load() != nullptr; }

}  // namespace cz
