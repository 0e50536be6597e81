// Encoding facts shared by the GGUF reader and writer (internal to ddcore/tensor).
#pragma once
#include <cstddef>
#include <cstdint>

#include "gguf.h"

// GGUF is little-endian and we copy integers straight from the file.
static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__, "GGUF I/O assumes a little-endian host");

namespace dd {

constexpr uint32_t kGgufVersion = 3;
constexpr const char* kKeyAlignment = "general.alignment";

inline bool gguf_type_is_valid(uint32_t id) { return id <= uint32_t(GgufType::F64); }

// Bytes of a fixed-size value; 0 for strings and arrays.
inline size_t gguf_fixed_size(GgufType t) {
    switch (t) {
    case GgufType::U8: case GgufType::I8: case GgufType::BOOL: return 1;
    case GgufType::U16: case GgufType::I16: return 2;
    case GgufType::U32: case GgufType::I32: case GgufType::F32: return 4;
    case GgufType::U64: case GgufType::I64: case GgufType::F64: return 8;
    case GgufType::STR: case GgufType::ARR: return 0;
    }
    return 0;
}

// Fewest bytes a value can occupy: bounds how many of them can fit in a file.
inline size_t gguf_min_size(GgufType t) {
    if (t == GgufType::STR) return 8;        // length
    if (t == GgufType::ARR) return 4 + 8;    // element type + count
    return gguf_fixed_size(t);
}

// Byte size of a tensor of shape ne[0..n_dims), ne[0] a multiple of the block size; false if it
// does not fit in size_t (dtype_row_bytes itself does not check for overflow).
inline bool gguf_tensor_bytes(DType type, int n_dims, const int64_t* ne, size_t* out) {
    const DTypeTraits& tr = dtype_traits(type);
    size_t row_max;
    if (__builtin_mul_overflow(size_t(ne[0] / tr.block_size), tr.block_bytes, &row_max)) return false;
    size_t bytes = dtype_row_bytes(type, ne[0]);
    for (int d = 1; d < n_dims; d++)
        if (__builtin_mul_overflow(bytes, size_t(ne[d]), &bytes)) return false;
    *out = bytes;
    return true;
}

inline size_t gguf_align(size_t x, size_t alignment) { return (x + alignment - 1) / alignment * alignment; }

} // namespace dd
