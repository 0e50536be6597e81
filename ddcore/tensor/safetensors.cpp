// Safetensors reader: header parsed with nlohmann-json, data validated against the file.
#include "safetensors.h"

#include <algorithm>
#include <cinttypes>
#include <cstring>
#include <nlohmann/json.hpp>
#include <set>

#include "error.h"
#include "quant.h"

namespace dd {

namespace {

struct DTypeInfo {
    StDType type;
    const char* name;
    size_t size;
};

const DTypeInfo kDTypes[] = {
    {StDType::BOOL, "BOOL", 1}, {StDType::U8, "U8", 1},    {StDType::I8, "I8", 1},
    {StDType::U16, "U16", 2},   {StDType::I16, "I16", 2},  {StDType::F16, "F16", 2},
    {StDType::BF16, "BF16", 2}, {StDType::U32, "U32", 4},  {StDType::I32, "I32", 4},
    {StDType::F32, "F32", 4},   {StDType::U64, "U64", 8},  {StDType::I64, "I64", 8},
    {StDType::F64, "F64", 8},
};

const DTypeInfo& info(StDType t) {
    for (const DTypeInfo& d : kDTypes)
        if (d.type == t) return d;
    fail("internal error: unknown safetensors dtype %d", int(t));
}

// The safetensors library refuses headers above 100 MB; so do we (a corrupt length field
// would otherwise make us parse gigabytes of tensor data as JSON).
constexpr uint64_t kMaxHeaderBytes = 100u << 20;

using nlohmann::json;

std::string shape_to_string(const std::vector<int64_t>& s) {
    std::string r = "(";
    for (size_t i = 0; i < s.size(); i++) r += (i ? ", " : "") + std::to_string(s[i]);
    if (s.size() == 1) r += ",";
    return r + ")";
}

// A non-negative integer JSON value, or an error naming the tensor and field.
uint64_t as_count(const json& v, const std::string& path, const std::string& name, const char* field) {
    if (v.is_number_unsigned()) return v.get<uint64_t>();
    if (v.is_number_integer() && v.get<int64_t>() >= 0) return uint64_t(v.get<int64_t>());
    fail("%s: tensor '%s': %s contains %s, expected a non-negative integer", path.c_str(), name.c_str(), field,
         v.dump().c_str());
}

} // namespace

bool st_dtype_from_name(const std::string& name, StDType* out) {
    for (const DTypeInfo& d : kDTypes) {
        if (name == d.name) {
            if (out) *out = d.type;
            return true;
        }
    }
    return false;
}

const char* st_dtype_name(StDType t) { return info(t).name; }
size_t st_dtype_size(StDType t) { return info(t).size; }

int64_t SafetensorsTensor::numel() const {
    int64_t n = 1;
    for (int64_t d : shape) n *= d;
    return n;
}

std::string SafetensorsTensor::shape_str() const { return shape_to_string(shape); }

// ---- opening ----------------------------------------------------------------------------

std::unique_ptr<SafetensorsFile> SafetensorsFile::open(const std::string& path) { return parse_bytes(MappedFile(path), path); }

std::unique_ptr<SafetensorsFile> SafetensorsFile::open_memory(const void* data, size_t size, const std::string& name) {
    return parse_bytes(MappedFile::borrow(data, size), name);
}

std::unique_ptr<SafetensorsFile> SafetensorsFile::parse_bytes(MappedFile bytes, const std::string& name) {
    std::unique_ptr<SafetensorsFile> f(new SafetensorsFile());
    f->path_ = name;
    f->file_ = std::move(bytes);
    f->parse();
    return f;
}

SafetensorsFile::~SafetensorsFile() = default;

// ---- header validation ------------------------------------------------------------------

void SafetensorsFile::parse() {
    const uint8_t* base = file_.data();
    const size_t size = file_.size();
    const char* path = path_.c_str();
    if (size < 8)
        fail("%s: not a safetensors file: %zu bytes, too short for the 8-byte header length", path, size);
    uint64_t hlen;
    std::memcpy(&hlen, base, 8);  // little-endian on every platform we build for
    if (hlen > kMaxHeaderBytes)
        fail("%s: not a safetensors file: header length %" PRIu64 " is over the 100 MB limit", path, hlen);
    if (hlen > size - 8)
        fail("%s: truncated: the header needs %" PRIu64 " bytes but only %zu follow the length field", path, hlen,
             size - 8);
    const char* hbeg = reinterpret_cast<const char*>(base + 8);
    const uint8_t* data = base + 8 + hlen;
    const uint64_t data_size = size - 8 - hlen;

    // The callback sees every key of the top-level object, so duplicates (which a JSON object
    // would silently collapse) are caught.
    std::set<std::string> seen;
    std::string duplicate;
    json::parser_callback_t on_event = [&](int depth, json::parse_event_t ev, json& parsed) {
        if (ev == json::parse_event_t::key && depth == 1) {
            std::string k = parsed.get<std::string>();
            if (!seen.insert(k).second && duplicate.empty()) duplicate = k;
        }
        return true;
    };
    json header;
    try {
        header = json::parse(hbeg, hbeg + hlen, on_event);
    } catch (const json::exception& e) {
        fail("%s: the %" PRIu64 "-byte header is not valid JSON: %s", path, hlen, e.what());
    }
    if (!header.is_object()) fail("%s: the header is %s, expected a JSON object", path, header.type_name());
    if (!duplicate.empty()) fail("%s: tensor '%s' appears twice in the header", path, duplicate.c_str());

    for (auto it = header.begin(); it != header.end(); ++it) {
        const std::string& name = it.key();
        const json& e = it.value();
        if (name == "__metadata__") {
            if (!e.is_object()) fail("%s: __metadata__ is %s, expected an object of strings", path, e.type_name());
            for (auto m = e.begin(); m != e.end(); ++m) {
                if (!m.value().is_string())
                    fail("%s: __metadata__ entry '%s' is %s, expected a string", path, m.key().c_str(),
                         m.value().type_name());
                metadata_[m.key()] = m.value().get<std::string>();
            }
            continue;
        }
        const char* nm = name.c_str();
        if (!e.is_object()) fail("%s: tensor '%s': entry is %s, expected an object", path, nm, e.type_name());
        for (const char* field : {"dtype", "shape", "data_offsets"})
            if (!e.contains(field)) fail("%s: tensor '%s': '%s' is missing", path, nm, field);
        const json& jd = e["dtype"];
        const json& js = e["shape"];
        const json& jo = e["data_offsets"];
        if (!jd.is_string()) fail("%s: tensor '%s': dtype is %s, expected a string", path, nm, jd.type_name());

        SafetensorsTensor t{};
        t.name = name;
        const std::string dname = jd.get<std::string>();
        if (!st_dtype_from_name(dname, &t.dtype)) fail("%s: tensor '%s': unsupported dtype '%s'", path, nm, dname.c_str());
        if (!js.is_array()) fail("%s: tensor '%s': shape is %s, expected an array", path, nm, js.type_name());
        uint64_t numel = 1;
        for (const json& d : js) {
            uint64_t n = as_count(d, path_, name, "shape");
            if (n > uint64_t(INT64_MAX) || __builtin_mul_overflow(numel, n, &numel))
                fail("%s: tensor '%s': shape %s overflows", path, nm, js.dump().c_str());
            t.shape.push_back(int64_t(n));
        }
        if (!jo.is_array() || jo.size() != 2)
            fail("%s: tensor '%s': data_offsets is %s, expected [begin, end]", path, nm, jo.dump().c_str());
        const uint64_t begin = as_count(jo[0], path_, name, "data_offsets");
        const uint64_t end = as_count(jo[1], path_, name, "data_offsets");
        if (end < begin)
            fail("%s: tensor '%s': data_offsets [%" PRIu64 ", %" PRIu64 ") end before they begin", path, nm, begin, end);
        uint64_t need;
        if (__builtin_mul_overflow(numel, uint64_t(st_dtype_size(t.dtype)), &need))
            fail("%s: tensor '%s': byte size overflows", path, nm);
        if (need != end - begin)
            fail("%s: tensor '%s': dtype %s and shape %s need %" PRIu64 " bytes but data_offsets [%" PRIu64
                 ", %" PRIu64 ") hold %" PRIu64,
                 path, nm, dname.c_str(), t.shape_str().c_str(), need, begin, end, end - begin);
        if (end > data_size)
            fail("%s: tensor '%s': data_offsets [%" PRIu64 ", %" PRIu64 ") run past the end of the %" PRIu64
                 "-byte data section (file truncated?)",
                 path, nm, begin, end, data_size);
        t.offset = begin;
        t.nbytes = size_t(end - begin);
        t.data = data + begin;
        tensors_.push_back(std::move(t));
    }

    // Tensors must tile the data section exactly, in offset order, as the format requires.
    std::stable_sort(tensors_.begin(), tensors_.end(), [](const SafetensorsTensor& a, const SafetensorsTensor& b) {
        return a.offset != b.offset ? a.offset < b.offset : a.nbytes < b.nbytes;
    });
    uint64_t cursor = 0;
    const SafetensorsTensor* prev = nullptr;
    for (const SafetensorsTensor& t : tensors_) {
        if (t.offset < cursor)
            fail("%s: tensors '%s' and '%s' overlap (data_offsets [%" PRIu64 ", %" PRIu64 ") and [%" PRIu64
                 ", %" PRIu64 "))",
                 path, prev->name.c_str(), t.name.c_str(), prev->offset, uint64_t(prev->offset + prev->nbytes),
                 t.offset, uint64_t(t.offset + t.nbytes));
        if (t.offset > cursor)
            fail("%s: bytes [%" PRIu64 ", %" PRIu64 ") of the data section before tensor '%s' belong to no tensor",
                 path, cursor, t.offset, t.name.c_str());
        cursor = t.offset + t.nbytes;
        prev = &t;
    }
    if (cursor != data_size)
        fail("%s: the last %" PRIu64 " bytes of the data section belong to no tensor", path, data_size - cursor);
    for (size_t i = 0; i < tensors_.size(); i++) index_[tensors_[i].name] = i;
}

// ---- access -----------------------------------------------------------------------------

std::vector<std::string> SafetensorsFile::names() const {
    std::vector<std::string> r;
    r.reserve(tensors_.size());
    for (const SafetensorsTensor& t : tensors_) r.push_back(t.name);
    return r;
}

const SafetensorsTensor* SafetensorsFile::find(const std::string& name) const {
    auto it = index_.find(name);
    return it == index_.end() ? nullptr : &tensors_[it->second];
}

const SafetensorsTensor& SafetensorsFile::get(const std::string& name) const {
    const SafetensorsTensor* t = find(name);
    if (!t) fail("%s: tensor '%s' is not in the file", path_.c_str(), name.c_str());
    return *t;
}

namespace {
template <class T> void convert_as(const uint8_t* src, int64_t n, float* out) {
    for (int64_t i = 0; i < n; i++) {
        T v;
        std::memcpy(&v, src + size_t(i) * sizeof(T), sizeof(T));
        out[i] = float(v);
    }
}
} // namespace

void SafetensorsFile::read_floats(const SafetensorsTensor& t, int64_t first, int64_t n, float* out) {
    if (first < 0 || n < 0 || first + n > t.numel())
        fail("tensor '%s': elements [%lld, %lld) are outside its %lld elements", t.name.c_str(), (long long)first,
             (long long)(first + n), (long long)t.numel());
    const uint8_t* src = t.data + size_t(first) * st_dtype_size(t.dtype);
    switch (t.dtype) {
    case StDType::BOOL: for (int64_t i = 0; i < n; i++) out[i] = src[i] ? 1.0f : 0.0f; break;
    case StDType::U8: convert_as<uint8_t>(src, n, out); break;
    case StDType::I8: convert_as<int8_t>(src, n, out); break;
    case StDType::U16: convert_as<uint16_t>(src, n, out); break;
    case StDType::I16: convert_as<int16_t>(src, n, out); break;
    case StDType::U32: convert_as<uint32_t>(src, n, out); break;
    case StDType::I32: convert_as<int32_t>(src, n, out); break;
    case StDType::U64: convert_as<uint64_t>(src, n, out); break;
    case StDType::I64: convert_as<int64_t>(src, n, out); break;
    case StDType::F32: if (n) std::memcpy(out, src, size_t(n) * 4); break;
    case StDType::F64: convert_as<double>(src, n, out); break;
    case StDType::F16:
    case StDType::BF16: {
        const bool half = t.dtype == StDType::F16;
        for (int64_t i = 0; i < n; i++) {
            uint16_t h;
            std::memcpy(&h, src + size_t(i) * 2, 2);
            out[i] = half ? fp16_to_fp32(h) : bf16_to_fp32(h);
        }
        break;
    }
    }
}

std::vector<float> SafetensorsFile::to_floats(const SafetensorsTensor& t) {
    std::vector<float> v(size_t(t.numel()));
    read_floats(t, 0, t.numel(), v.data());
    return v;
}

std::vector<float> SafetensorsFile::to_floats(const std::string& name) const { return to_floats(get(name)); }

} // namespace dd
