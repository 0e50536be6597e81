// Strict reader for .safetensors files (the upstream checkpoints and the golden fixtures).
// Layout: u64 little-endian header length N, N bytes of JSON
// {"name": {"dtype": "F32", "shape": [..], "data_offsets": [begin, end]}, "__metadata__": {..}},
// then the data section; offsets are relative to its start. The file is mapped read-only and
// every entry is validated against it (dtype x shape == byte span, inside the file, no overlap,
// no holes), so a bad file fails at open with a message naming the file, the tensor and the fault.
#pragma once
#include <cstddef>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "mapped_file.h"

namespace dd {

enum class StDType { BOOL, U8, I8, U16, I16, F16, BF16, U32, I32, F32, U64, I64, F64 };

// "F32" -> StDType::F32; false for a name we do not know.
bool st_dtype_from_name(const std::string& name, StDType* out);
const char* st_dtype_name(StDType t);
size_t st_dtype_size(StDType t);

struct SafetensorsTensor {
    std::string name;
    StDType dtype;
    std::vector<int64_t> shape;  // PyTorch order (outermost first); empty for a 0-d tensor
    const uint8_t* data;         // into the mapping; not necessarily aligned
    size_t nbytes;
    uint64_t offset;             // from the start of the data section
    int64_t numel() const;
    std::string shape_str() const;  // "(72, 24)", "()" for 0-d
};

class SafetensorsFile {
public:
    static std::unique_ptr<SafetensorsFile> open(const std::string& path);
    // Over a caller-owned buffer that must outlive the object; `name` stands in for the path.
    static std::unique_ptr<SafetensorsFile> open_memory(const void* data, size_t size, const std::string& name);
    ~SafetensorsFile();
    SafetensorsFile(const SafetensorsFile&) = delete;
    SafetensorsFile& operator=(const SafetensorsFile&) = delete;

    const std::string& path() const { return path_; }
    size_t file_size() const { return file_.size(); }
    const std::vector<SafetensorsTensor>& tensors() const { return tensors_; }  // in data order
    std::vector<std::string> names() const;                                      // in data order
    const std::map<std::string, std::string>& metadata() const { return metadata_; }

    const SafetensorsTensor* find(const std::string& name) const;  // nullptr if absent
    const SafetensorsTensor& get(const std::string& name) const;   // throws naming file + tensor

    // The tensor's values as floats (every dtype converts; integers exactly up to 2^24).
    std::vector<float> to_floats(const std::string& name) const;
    static std::vector<float> to_floats(const SafetensorsTensor& t);
    // Elements [first, first + n) of t converted into out.
    static void read_floats(const SafetensorsTensor& t, int64_t first, int64_t n, float* out);

private:
    SafetensorsFile() = default;
    static std::unique_ptr<SafetensorsFile> parse_bytes(MappedFile bytes, const std::string& name);
    void parse();

    std::string path_;
    MappedFile file_;  // the mapping of open(), or the buffer of open_memory
    std::vector<SafetensorsTensor> tensors_;
    std::map<std::string, size_t> index_;
    std::map<std::string, std::string> metadata_;
};

} // namespace dd
