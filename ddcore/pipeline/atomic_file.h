// Output files appear whole or not at all: bytes go to "<path>.tmp" and are renamed onto
// `path` only by commit(). A writer that throws (or is destroyed uncommitted) removes the
// temporary, so a failed run never leaves a half-written output behind.
// A symbolic link as `path` is written through and anything else that is not a regular file is
// refused (tensor/file_target.h).
#pragma once
#include <cstddef>
#include <cstdio>
#include <string>
#include <vector>

namespace dd {

class AtomicFile {
public:
    // Creates the parent directories of `path` and opens "<path>.tmp" (beside a link's target);
    // dd::Error on failure.
    explicit AtomicFile(const std::string& path);
    ~AtomicFile();  // removes the temporary unless committed
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    void write(const void* data, size_t size);  // dd::Error naming the file on a short write
    void commit();                              // flush, close, rename onto the final name
    const std::string& path() const { return path_; }  // the file replaced (a link resolved)

private:
    std::string path_, tmp_;
    FILE* f_ = nullptr;
    bool committed_ = false;
};

// The whole file in one call.
void write_file_atomic(const std::string& path, const void* data, size_t size);
inline void write_file_atomic(const std::string& path, const std::vector<unsigned char>& bytes) {
    write_file_atomic(path, bytes.data(), bytes.size());
}

} // namespace dd
