#include "pipeline/file_util.h"

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>

#include "tensor/error.h"

namespace dd {

std::vector<uint8_t> read_file_bytes(const std::string& path, const std::string& what) {
    const std::string prefix = what.empty() ? "" : what + ": ";
    // Devices and pipes are refused up front: /dev/zero would fill memory, a FIFO would block.
    std::error_code ec;
    const std::filesystem::file_status st = std::filesystem::status(path, ec);
    if (std::filesystem::is_directory(st)) fail("%scannot open \"%s\": it is a directory", prefix.c_str(), path.c_str());
    if (std::filesystem::exists(st) && !std::filesystem::is_regular_file(st))
        fail("%scannot open \"%s\": not a regular file", prefix.c_str(), path.c_str());
    FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) fail("%scannot open \"%s\": %s", prefix.c_str(), path.c_str(), std::strerror(errno));
    std::vector<uint8_t> bytes;
    uint8_t buf[1 << 16];
    size_t n;
    while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) bytes.insert(bytes.end(), buf, buf + n);
    const bool bad = std::ferror(f) != 0;
    std::fclose(f);
    if (bad) fail("%scannot read \"%s\"", prefix.c_str(), path.c_str());
    return bytes;
}

std::string resolve_relative(const std::string& base_file, const std::string& rel) {
    const std::filesystem::path p(rel);
    if (p.is_absolute()) return rel;
    return (std::filesystem::path(base_file).parent_path() / p).lexically_normal().string();
}

} // namespace dd
