#include "file_target.h"

#include <filesystem>
#include <system_error>

#include "error.h"

namespace dd {

std::string replacement_target(const std::string& path) {
    namespace fs = std::filesystem;
    std::error_code ec;
    const fs::file_status st = fs::status(path, ec);
    const bool link = fs::is_symlink(fs::symlink_status(path, ec));
    if (!fs::exists(st)) {
        if (link) fail("%s: is a link to a missing file; refusing to write through it", path.c_str());
        return path;
    }
    if (!fs::is_regular_file(st))
        fail("%s: exists and is not a regular file (%s); refusing to replace it", path.c_str(),
             fs::is_directory(st) ? "a directory" : "a device, pipe or socket");
    if (!link) return path;
    const fs::path target = fs::canonical(path, ec);
    if (ec) fail("%s: cannot resolve the link (%s)", path.c_str(), ec.message().c_str());
    return target.string();
}

bool same_file(const std::string& a, const std::string& b) {
    std::error_code ec;
    return std::filesystem::equivalent(a, b, ec) && !ec;
}

} // namespace dd
