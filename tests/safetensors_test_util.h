// Builds safetensors files in memory for the reader and converter tests, including broken ones.
#pragma once
#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

#include "tensor/safetensors.h"

namespace ddtest {

struct StEntry {
    std::string name, dtype;
    std::vector<int64_t> shape;
    std::vector<uint8_t> bytes;
};

inline std::vector<uint8_t> f32_bytes(const std::vector<float>& v) {
    std::vector<uint8_t> b(v.size() * 4);
    if (!v.empty()) std::memcpy(b.data(), v.data(), b.size());
    return b;
}

inline std::string json_shape(const std::vector<int64_t>& s) {
    std::string r = "[";
    for (size_t i = 0; i < s.size(); i++) r += (i ? "," : "") + std::to_string(s[i]);
    return r + "]";
}

// A file from a literal header and data section.
inline std::vector<uint8_t> raw_safetensors(const std::string& header, const std::vector<uint8_t>& data) {
    std::vector<uint8_t> f(8 + header.size() + data.size());
    const uint64_t n = header.size();
    std::memcpy(f.data(), &n, 8);
    std::memcpy(f.data() + 8, header.data(), header.size());
    if (!data.empty()) std::memcpy(f.data() + 8 + header.size(), data.data(), data.size());
    return f;
}

// A well-formed file holding the entries in order.
inline std::vector<uint8_t> build_safetensors(const std::vector<StEntry>& es) {
    std::string h = "{\"__metadata__\":{\"format\":\"pt\"}";
    std::vector<uint8_t> data;
    for (const StEntry& e : es) {
        h += ",\"" + e.name + "\":{\"dtype\":\"" + e.dtype + "\",\"shape\":" + json_shape(e.shape) +
             ",\"data_offsets\":[" + std::to_string(data.size()) + "," + std::to_string(data.size() + e.bytes.size()) +
             "]}";
        data.insert(data.end(), e.bytes.begin(), e.bytes.end());
    }
    h += "}";
    while ((8 + h.size()) % 8) h += ' ';  // like the reference writer: data starts 8-byte aligned
    return raw_safetensors(h, data);
}

// Every tensor of an opened file as entries (to rebuild it with changes).
inline std::vector<StEntry> entries_of(const dd::SafetensorsFile& f) {
    std::vector<StEntry> es;
    for (const dd::SafetensorsTensor& t : f.tensors())
        es.push_back({t.name, dd::st_dtype_name(t.dtype), t.shape, std::vector<uint8_t>(t.data, t.data + t.nbytes)});
    return es;
}

} // namespace ddtest
