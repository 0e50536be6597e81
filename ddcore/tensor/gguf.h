// GGUF v3 files: a strict, bounds-checked reader over a read-only mapping, and a streaming
// writer. Layout (little-endian): "GGUF", version u32, n_tensors u64, n_kv u64, the key/value
// pairs, the tensor infos, padding to `general.alignment`, then the tensor data, each tensor at
// an aligned offset from the start of the data section.
#pragma once
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "dtype.h"
#include "mapped_file.h"

namespace dd {

// Metadata value types, numbered as in the GGUF spec.
enum class GgufType : uint32_t {
    U8 = 0, I8 = 1, U16 = 2, I16 = 3, U32 = 4, I32 = 5, F32 = 6,
    BOOL = 7, STR = 8, ARR = 9, U64 = 10, I64 = 11, F64 = 12,
};

// "uint8", "float32", "string", "array", ... ("type id 99" for an unknown id).
std::string gguf_type_name(GgufType t);

constexpr uint32_t kGgufDefaultAlignment = 32;
constexpr size_t kGgufMaxNameBytes = 63;  // ggml stores names in char[64] with a NUL
constexpr int kGgufMaxDims = 4;
constexpr int kGgufMaxArrayDepth = 8;     // nested arrays deeper than this are rejected

// One metadata entry as stored in the file. `data`/`size` are the value's encoded bytes (for an
// array: its elements, after the element type and count), valid while the GgufFile lives.
struct GgufKv {
    std::string key;
    GgufType type;
    GgufType elem_type;  // arrays only (else == type)
    uint64_t count;      // arrays: number of elements; else 1
    const uint8_t* data;
    size_t size;
};

struct GgufTensor {
    std::string name;
    DType type;
    int n_dims;
    int64_t ne[kGgufMaxDims];  // ne[0] is the innermost (contiguous) dimension; unused ones are 1
    int64_t n_elements;
    uint64_t offset;           // from the start of the data section
    size_t nbytes;
    const void* data;          // points into the mapping
};

class GgufFile {
public:
    // Maps `path` read-only and validates all of it; throws dd::Error naming the file and the fault.
    static std::unique_ptr<GgufFile> open(const std::string& path);
    // Same over a caller-owned buffer (not copied: it must outlive the GgufFile). `name` is used
    // in messages in place of a path.
    static std::unique_ptr<GgufFile> open_memory(const void* data, size_t size, const std::string& name);
    ~GgufFile();
    GgufFile(const GgufFile&) = delete;
    GgufFile& operator=(const GgufFile&) = delete;

    const std::string& path() const { return path_; }
    uint32_t version() const { return version_; }
    uint32_t alignment() const { return alignment_; }
    size_t data_offset() const { return data_offset_; }
    size_t file_size() const { return file_.size(); }

    // ---- metadata ----
    const std::vector<GgufKv>& kvs() const { return kvs_; }
    bool has(const std::string& key) const { return find_kv(key) != nullptr; }
    const GgufKv* find_kv(const std::string& key) const;
    // Human-readable value for dump tools; arrays show at most `max_items` elements per level.
    std::string value_to_string(const GgufKv& kv, size_t max_items = 16) const;

    // Typed access. Integers convert between integer types when the value fits; floats accept
    // float32 or float64. A missing key, a type mismatch or a value out of range throws dd::Error
    // naming the file, the key, the expected and the actual type. get_or returns `def` only when
    // the key is absent (a present key of the wrong type still throws).
    // T: uint8_t..int64_t, float, double, bool, std::string, std::vector of any of these,
    // std::vector<std::vector<std::string>>.
    template <class T> T get(const std::string& key) const;
    template <class T> T get_or(const std::string& key, const T& def) const {
        return has(key) ? get<T>(key) : def;
    }

    uint8_t get_u8(const std::string& k) const { return get<uint8_t>(k); }
    int8_t get_i8(const std::string& k) const { return get<int8_t>(k); }
    uint16_t get_u16(const std::string& k) const { return get<uint16_t>(k); }
    int16_t get_i16(const std::string& k) const { return get<int16_t>(k); }
    uint32_t get_u32(const std::string& k) const { return get<uint32_t>(k); }
    int32_t get_i32(const std::string& k) const { return get<int32_t>(k); }
    uint64_t get_u64(const std::string& k) const { return get<uint64_t>(k); }
    int64_t get_i64(const std::string& k) const { return get<int64_t>(k); }
    float get_f32(const std::string& k) const { return get<float>(k); }
    double get_f64(const std::string& k) const { return get<double>(k); }
    bool get_bool(const std::string& k) const { return get<bool>(k); }
    std::string get_str(const std::string& k) const { return get<std::string>(k); }
    std::vector<int32_t> get_arr_i32(const std::string& k) const { return get<std::vector<int32_t>>(k); }
    std::vector<int64_t> get_arr_i64(const std::string& k) const { return get<std::vector<int64_t>>(k); }
    std::vector<uint32_t> get_arr_u32(const std::string& k) const { return get<std::vector<uint32_t>>(k); }
    std::vector<float> get_arr_f32(const std::string& k) const { return get<std::vector<float>>(k); }
    std::vector<double> get_arr_f64(const std::string& k) const { return get<std::vector<double>>(k); }
    std::vector<bool> get_arr_bool(const std::string& k) const { return get<std::vector<bool>>(k); }
    std::vector<std::string> get_arr_str(const std::string& k) const { return get<std::vector<std::string>>(k); }
    std::vector<std::vector<std::string>> get_arr_arr_str(const std::string& k) const {
        return get<std::vector<std::vector<std::string>>>(k);
    }

    uint32_t get_u32_or(const std::string& k, uint32_t d) const { return get_or<uint32_t>(k, d); }
    int32_t get_i32_or(const std::string& k, int32_t d) const { return get_or<int32_t>(k, d); }
    uint64_t get_u64_or(const std::string& k, uint64_t d) const { return get_or<uint64_t>(k, d); }
    int64_t get_i64_or(const std::string& k, int64_t d) const { return get_or<int64_t>(k, d); }
    float get_f32_or(const std::string& k, float d) const { return get_or<float>(k, d); }
    double get_f64_or(const std::string& k, double d) const { return get_or<double>(k, d); }
    bool get_bool_or(const std::string& k, bool d) const { return get_or<bool>(k, d); }
    std::string get_str_or(const std::string& k, const std::string& d) const { return get_or<std::string>(k, d); }
    std::vector<int32_t> get_arr_i32_or(const std::string& k, const std::vector<int32_t>& d) const {
        return get_or<std::vector<int32_t>>(k, d);
    }
    std::vector<float> get_arr_f32_or(const std::string& k, const std::vector<float>& d) const {
        return get_or<std::vector<float>>(k, d);
    }
    std::vector<std::string> get_arr_str_or(const std::string& k, const std::vector<std::string>& d) const {
        return get_or<std::vector<std::string>>(k, d);
    }

    // ---- tensors (in file order) ----
    const std::vector<GgufTensor>& tensors() const { return tensors_; }
    const GgufTensor* find_tensor(const std::string& name) const;  // nullptr if absent
    const GgufTensor& tensor(const std::string& name) const;        // throws if absent

private:
    GgufFile() = default;
    static std::unique_ptr<GgufFile> parse_bytes(MappedFile bytes, const std::string& name);
    void parse();
    const GgufKv& kv_or_throw(const std::string& key) const;

    std::string path_;
    MappedFile file_;  // the mapping of open(), or the buffer of open_memory
    uint32_t version_ = 0;
    uint32_t alignment_ = kGgufDefaultAlignment;
    size_t data_offset_ = 0;
    std::vector<GgufKv> kvs_;
    std::vector<GgufTensor> tensors_;
    std::vector<std::pair<std::string, size_t>> kv_index_;      // sorted by key
    std::vector<std::pair<std::string, size_t>> tensor_index_;  // sorted by name
};

// Builds a GGUF file: metadata and tensors in the order added, tensor data streamed at write()
// time so models far larger than memory can be written.
class GgufWriter {
public:
    // Receives the next `n` bytes of a tensor's data; a producer calls it until it has passed
    // exactly the tensor's byte size.
    using Emit = std::function<void(const void* data, size_t n)>;
    using Producer = std::function<void(const Emit& emit)>;

    GgufWriter();
    ~GgufWriter();
    GgufWriter(GgufWriter&&) noexcept;
    GgufWriter& operator=(GgufWriter&&) noexcept;
    GgufWriter(const GgufWriter&) = delete;  // producers may own resources; copies would share them
    GgufWriter& operator=(const GgufWriter&) = delete;

    // Each key may be set once (a second set throws). "general.alignment" (uint32, a power of
    // two) sets the data alignment, default 32.
    void set_u8(const std::string& key, uint8_t v);
    void set_i8(const std::string& key, int8_t v);
    void set_u16(const std::string& key, uint16_t v);
    void set_i16(const std::string& key, int16_t v);
    void set_u32(const std::string& key, uint32_t v);
    void set_i32(const std::string& key, int32_t v);
    void set_u64(const std::string& key, uint64_t v);
    void set_i64(const std::string& key, int64_t v);
    void set_f32(const std::string& key, float v);
    void set_f64(const std::string& key, double v);
    void set_bool(const std::string& key, bool v);
    void set_str(const std::string& key, const std::string& v);
    void set_arr_u8(const std::string& key, const std::vector<uint8_t>& v);
    void set_arr_i8(const std::string& key, const std::vector<int8_t>& v);
    void set_arr_u16(const std::string& key, const std::vector<uint16_t>& v);
    void set_arr_i16(const std::string& key, const std::vector<int16_t>& v);
    void set_arr_u32(const std::string& key, const std::vector<uint32_t>& v);
    void set_arr_i32(const std::string& key, const std::vector<int32_t>& v);
    void set_arr_u64(const std::string& key, const std::vector<uint64_t>& v);
    void set_arr_i64(const std::string& key, const std::vector<int64_t>& v);
    void set_arr_f32(const std::string& key, const std::vector<float>& v);
    void set_arr_f64(const std::string& key, const std::vector<double>& v);
    void set_arr_bool(const std::string& key, const std::vector<bool>& v);
    void set_arr_str(const std::string& key, const std::vector<std::string>& v);
    void set_arr_arr_str(const std::string& key, const std::vector<std::vector<std::string>>& v);
    void set_alignment(uint32_t alignment) { set_u32("general.alignment", alignment); }
    // Copies an entry read from another file unchanged (e.g. when re-quantizing a model).
    void copy_kv(const GgufKv& kv);
    bool has(const std::string& key) const;

    // Adds a tensor of shape ne[0..n_dims) (ne[0] innermost). Its byte size is derived from the
    // type and shape. The pointer form must stay valid until write() returns.
    void add_tensor(const std::string& name, DType type, int n_dims, const int64_t* ne, const void* data);
    void add_tensor(const std::string& name, DType type, int n_dims, const int64_t* ne, Producer produce);
    size_t n_tensors() const;

    // Writes `path + ".tmp"`, then renames it to `path`; on any error the temporary is removed.
    // A link as `path` is written through; a directory or device there is refused (file_target.h).
    void write(const std::string& path) const;

private:
    struct Kv;
    struct Tensor;
    void add_kv(const std::string& key, GgufType type, std::vector<uint8_t> encoded);
    void add_tensor_impl(const std::string& name, DType type, int n_dims, const int64_t* ne,
                         const void* data, Producer produce);
    std::vector<Kv> kvs_;
    std::vector<Tensor> tensors_;
    uint32_t alignment_ = kGgufDefaultAlignment;
};

} // namespace dd
