// A whole file mapped read-only (the model readers' backing store): opens, checks it is a
// regular file, maps it, and unmaps on destruction. Errors name the file.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace dd {

class MappedFile {
public:
    MappedFile() = default;
    explicit MappedFile(const std::string& path);  // throws dd::Error: cannot open / stat / map, not a regular file
    ~MappedFile();
    MappedFile(MappedFile&& o) noexcept;
    MappedFile& operator=(MappedFile&& o) noexcept;
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;

    const uint8_t* data() const { return static_cast<const uint8_t*>(map_); }  // null for an empty file
    size_t size() const { return size_; }

private:
    void* map_ = nullptr;
    size_t size_ = 0;
};

} // namespace dd
