// The model readers' bytes, read-only: a whole file mapped (opens, checks it is a regular file,
// maps it, unmaps on destruction; errors name the file), or a caller's buffer borrowed as it is
// (the readers' open_memory).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace dd {

class MappedFile {
public:
    MappedFile() = default;
    explicit MappedFile(const std::string& path);  // throws dd::Error: cannot open / stat / map, not a regular file
    // A caller-owned buffer, neither copied nor freed: it must outlive this object. Null data
    // reads as empty.
    static MappedFile borrow(const void* data, size_t size);
    ~MappedFile();
    MappedFile(MappedFile&& o) noexcept;
    MappedFile& operator=(MappedFile&& o) noexcept;
    MappedFile(const MappedFile&) = delete;
    MappedFile& operator=(const MappedFile&) = delete;

    const uint8_t* data() const { return data_; }  // null for an empty file
    size_t size() const { return size_; }

private:
    void release();

    const uint8_t* data_ = nullptr;
    size_t size_ = 0;
    bool mapped_ = false;  // data_ is our mapping (else borrowed or empty)
};

} // namespace dd
