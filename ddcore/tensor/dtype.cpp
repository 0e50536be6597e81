#include "dtype.h"

#include "error.h"

namespace dd {

namespace {

struct Entry {
    DType type;
    DTypeTraits traits;
};

// Block sizes/bytes follow ggml-common.h: fp16 scale (+ fp16 min) + packed quants.
const Entry kTypes[] = {
    {DType::F32, {"f32", 1, 4, false}},
    {DType::F16, {"f16", 1, 2, false}},
    {DType::BF16, {"bf16", 1, 2, false}},
    {DType::I32, {"i32", 1, 4, false}},
    {DType::Q4_0, {"q4_0", 32, 18, true}},
    {DType::Q4_1, {"q4_1", 32, 20, true}},
    {DType::Q5_0, {"q5_0", 32, 22, true}},
    {DType::Q5_1, {"q5_1", 32, 24, true}},
    {DType::Q8_0, {"q8_0", 32, 34, true}},
    // K-quants: super-blocks of 256 (ggml's QK_K).
    {DType::Q4_K, {"q4_k", 256, 144, true}},
    {DType::Q5_K, {"q5_k", 256, 176, true}},
    {DType::Q6_K, {"q6_k", 256, 210, true}},
};

// ggml writes the K-quant names with a capital K; accept that spelling too.
const struct { const char* alias; DType type; } kAliases[] = {
    {"q4_K", DType::Q4_K}, {"q5_K", DType::Q5_K}, {"q6_K", DType::Q6_K}};

const Entry* find(uint32_t id) {
    for (const Entry& e : kTypes)
        if (static_cast<uint32_t>(e.type) == id) return &e;
    return nullptr;
}

} // namespace

const DTypeTraits& dtype_traits(DType t) {
    const Entry* e = find(static_cast<uint32_t>(t));
    if (!e) fail("unknown element type id %u", static_cast<unsigned>(t));
    return e->traits;
}

bool dtype_is_known(uint32_t id) { return find(id) != nullptr; }

bool dtype_from_name(const std::string& name, DType* out) {
    for (const Entry& e : kTypes) {
        if (name == e.traits.name) {
            if (out) *out = e.type;
            return true;
        }
    }
    for (const auto& a : kAliases) {
        if (name == a.alias) {
            if (out) *out = a.type;
            return true;
        }
    }
    return false;
}

const char* dtype_name(DType t) { return dtype_traits(t).name; }

size_t dtype_row_bytes(DType t, int64_t n) {
    const DTypeTraits& tr = dtype_traits(t);
    if (n < 0) fail("row length %lld is negative", static_cast<long long>(n));
    if (n % tr.block_size != 0)
        fail("row of %lld elements is not a multiple of the %s block size %lld",
             static_cast<long long>(n), tr.name, static_cast<long long>(tr.block_size));
    return static_cast<size_t>(n / tr.block_size) * tr.block_bytes;
}

} // namespace dd
