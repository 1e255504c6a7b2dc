// The editor's page (src/edit/web/), embedded in the binary at build time by
// cmake/embed_web.cmake, so `cezanne edit` works with no network and no files.
#pragma once

#include <optional>
#include <string_view>

namespace cz {

// The bytes of src/edit/web/<name>, or nothing.
std::optional<std::string_view> webAsset(std::string_view name);

}  // namespace cz
