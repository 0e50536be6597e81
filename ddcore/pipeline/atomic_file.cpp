#include "pipeline/atomic_file.h"

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "tensor/error.h"
#include "tensor/file_target.h"

namespace dd {

AtomicFile::AtomicFile(const std::string& path) : path_(replacement_target(path)), tmp_(path_ + ".tmp") {
    const std::filesystem::path parent = std::filesystem::path(path_).parent_path();
    if (!parent.empty()) {
        std::error_code ec;
        std::filesystem::create_directories(parent, ec);
        if (ec) fail("%s: cannot create directory %s (%s)", path_.c_str(), parent.c_str(), ec.message().c_str());
    }
    f_ = std::fopen(tmp_.c_str(), "wb");
    if (!f_) fail("%s: cannot open for writing (%s)", tmp_.c_str(), std::strerror(errno));
}

AtomicFile::~AtomicFile() {
    if (committed_) return;
    if (f_) std::fclose(f_);
    std::remove(tmp_.c_str());
}

void AtomicFile::write(const void* data, size_t size) {
    if (!f_) fail("%s: write after commit", path_.c_str());
    if (size && std::fwrite(data, 1, size, f_) != size)
        fail("%s: write failed (%s)", tmp_.c_str(), std::strerror(errno));
}

void AtomicFile::commit() {
    if (!f_) fail("%s: committed twice", path_.c_str());
    const bool ok = std::fflush(f_) == 0;
    const int err = errno;
    const bool closed = std::fclose(f_) == 0;
    f_ = nullptr;
    if (!ok || !closed) fail("%s: write failed (%s)", tmp_.c_str(), std::strerror(ok ? errno : err));
    if (std::rename(tmp_.c_str(), path_.c_str()) != 0)
        fail("%s: cannot rename %s onto it (%s)", path_.c_str(), tmp_.c_str(), std::strerror(errno));
    committed_ = true;
}

void write_file_atomic(const std::string& path, const void* data, size_t size) {
    AtomicFile f(path);
    f.write(data, size);
    f.commit();
}

} // namespace dd
