// GGUF writer: metadata is encoded as it is set; tensor data is pulled from pointers or
// producers only while writing, straight into the file, so nothing large is ever buffered.
#include "gguf.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <type_traits>

#include "error.h"
#include "file_target.h"
#include "gguf_format.h"

namespace dd {

struct GgufWriter::Kv {
    std::string key;
    std::vector<uint8_t> bytes;  // key, type and value exactly as they go into the file
};

struct GgufWriter::Tensor {
    std::string name;
    DType type;
    int n_dims;
    int64_t ne[kGgufMaxDims];
    size_t nbytes;
    const void* data;
    Producer produce;
};

namespace {

struct Bytes {
    std::vector<uint8_t> v;
    void raw(const void* p, size_t n) {
        const uint8_t* b = static_cast<const uint8_t*>(p);
        v.insert(v.end(), b, b + n);
    }
    template <class T> void put(T x) { raw(&x, sizeof(T)); }
    void str(const std::string& s) {
        put<uint64_t>(s.size());
        raw(s.data(), s.size());
    }
};

template <class T> std::vector<uint8_t> encode_scalar(T x) {
    Bytes b;
    b.put<T>(x);
    return std::move(b.v);
}

template <class T> std::vector<uint8_t> encode_array(GgufType et, const std::vector<T>& xs) {
    Bytes b;
    b.put<uint32_t>(uint32_t(et));
    b.put<uint64_t>(xs.size());
    for (const T& x : xs) {
        if constexpr (std::is_same_v<T, std::string>) b.str(x);
        else if constexpr (std::is_same_v<T, bool>) b.put<uint8_t>(x ? 1 : 0);
        else b.put<T>(x);
    }
    return std::move(b.v);
}

// Sequential output with error checks; `pos` is the file offset reached.
struct Out {
    FILE* f;
    const std::string& path;
    uint64_t pos = 0;
    void write(const void* p, size_t n) {
        if (n && std::fwrite(p, 1, n, f) != n) fail("%s: write failed: %s", path.c_str(), std::strerror(errno));
        pos += n;
    }
    void write(const std::vector<uint8_t>& b) { write(b.data(), b.size()); }
    void pad_to(uint32_t alignment) {
        static const uint8_t zeros[256] = {};
        size_t n = gguf_align(pos, alignment) - pos;
        while (n) {
            size_t k = n < sizeof(zeros) ? n : sizeof(zeros);
            write(zeros, k);
            n -= k;
        }
    }
};

} // namespace

GgufWriter::GgufWriter() = default;
GgufWriter::~GgufWriter() = default;
GgufWriter::GgufWriter(GgufWriter&&) noexcept = default;
GgufWriter& GgufWriter::operator=(GgufWriter&&) noexcept = default;

bool GgufWriter::has(const std::string& key) const {
    for (const Kv& kv : kvs_)
        if (kv.key == key) return true;
    return false;
}

void GgufWriter::add_kv(const std::string& key, GgufType type, std::vector<uint8_t> encoded) {
    if (has(key)) fail("gguf writer: metadata key '%s' is set twice", key.c_str());
    if (key == kKeyAlignment) {
        if (type != GgufType::U32)
            fail("gguf writer: %s must be uint32, not %s", kKeyAlignment, gguf_type_name(type).c_str());
        uint32_t a;
        std::memcpy(&a, encoded.data(), 4);
        if (a == 0 || (a & (a - 1)) != 0) fail("gguf writer: %s = %u is not a power of two", kKeyAlignment, a);
        alignment_ = a;
    }
    Bytes b;
    b.str(key);
    b.put<uint32_t>(uint32_t(type));
    b.raw(encoded.data(), encoded.size());
    kvs_.push_back(Kv{key, std::move(b.v)});
}

void GgufWriter::set_u8(const std::string& k, uint8_t v) { add_kv(k, GgufType::U8, encode_scalar(v)); }
void GgufWriter::set_i8(const std::string& k, int8_t v) { add_kv(k, GgufType::I8, encode_scalar(v)); }
void GgufWriter::set_u16(const std::string& k, uint16_t v) { add_kv(k, GgufType::U16, encode_scalar(v)); }
void GgufWriter::set_i16(const std::string& k, int16_t v) { add_kv(k, GgufType::I16, encode_scalar(v)); }
void GgufWriter::set_u32(const std::string& k, uint32_t v) { add_kv(k, GgufType::U32, encode_scalar(v)); }
void GgufWriter::set_i32(const std::string& k, int32_t v) { add_kv(k, GgufType::I32, encode_scalar(v)); }
void GgufWriter::set_u64(const std::string& k, uint64_t v) { add_kv(k, GgufType::U64, encode_scalar(v)); }
void GgufWriter::set_i64(const std::string& k, int64_t v) { add_kv(k, GgufType::I64, encode_scalar(v)); }
void GgufWriter::set_f32(const std::string& k, float v) { add_kv(k, GgufType::F32, encode_scalar(v)); }
void GgufWriter::set_f64(const std::string& k, double v) { add_kv(k, GgufType::F64, encode_scalar(v)); }
void GgufWriter::set_bool(const std::string& k, bool v) { add_kv(k, GgufType::BOOL, encode_scalar<uint8_t>(v ? 1 : 0)); }
void GgufWriter::set_str(const std::string& k, const std::string& v) {
    Bytes b;
    b.str(v);
    add_kv(k, GgufType::STR, std::move(b.v));
}

#define DD_SET_ARR(fn, T, et) \
    void GgufWriter::fn(const std::string& k, const std::vector<T>& v) { add_kv(k, GgufType::ARR, encode_array(et, v)); }
DD_SET_ARR(set_arr_u8, uint8_t, GgufType::U8)
DD_SET_ARR(set_arr_i8, int8_t, GgufType::I8)
DD_SET_ARR(set_arr_u16, uint16_t, GgufType::U16)
DD_SET_ARR(set_arr_i16, int16_t, GgufType::I16)
DD_SET_ARR(set_arr_u32, uint32_t, GgufType::U32)
DD_SET_ARR(set_arr_i32, int32_t, GgufType::I32)
DD_SET_ARR(set_arr_u64, uint64_t, GgufType::U64)
DD_SET_ARR(set_arr_i64, int64_t, GgufType::I64)
DD_SET_ARR(set_arr_f32, float, GgufType::F32)
DD_SET_ARR(set_arr_f64, double, GgufType::F64)
DD_SET_ARR(set_arr_bool, bool, GgufType::BOOL)
DD_SET_ARR(set_arr_str, std::string, GgufType::STR)
#undef DD_SET_ARR

void GgufWriter::set_arr_arr_str(const std::string& k, const std::vector<std::vector<std::string>>& v) {
    Bytes b;
    b.put<uint32_t>(uint32_t(GgufType::ARR));
    b.put<uint64_t>(v.size());
    for (const auto& inner : v) {
        std::vector<uint8_t> e = encode_array(GgufType::STR, inner);
        b.raw(e.data(), e.size());
    }
    add_kv(k, GgufType::ARR, std::move(b.v));
}

void GgufWriter::copy_kv(const GgufKv& kv) {
    Bytes b;
    if (kv.type == GgufType::ARR) {
        b.put<uint32_t>(uint32_t(kv.elem_type));
        b.put<uint64_t>(kv.count);
    }
    b.raw(kv.data, kv.size);
    add_kv(kv.key, kv.type, std::move(b.v));
}

// ---- tensors ----------------------------------------------------------------------------

void GgufWriter::add_tensor(const std::string& name, DType type, int n_dims, const int64_t* ne, const void* data) {
    if (!data) fail("gguf writer: tensor '%s' has no data", name.c_str());
    add_tensor_impl(name, type, n_dims, ne, data, nullptr);
}

void GgufWriter::add_tensor(const std::string& name, DType type, int n_dims, const int64_t* ne, Producer produce) {
    if (!produce) fail("gguf writer: tensor '%s' has no producer", name.c_str());
    add_tensor_impl(name, type, n_dims, ne, nullptr, std::move(produce));
}

size_t GgufWriter::n_tensors() const { return tensors_.size(); }

void GgufWriter::add_tensor_impl(const std::string& name, DType type, int n_dims, const int64_t* ne,
                                 const void* data, Producer produce) {
    const char* nm = name.c_str();
    if (name.empty()) fail("gguf writer: empty tensor name");
    if (name.size() > kGgufMaxNameBytes)
        fail("gguf writer: tensor name '%s' is %zu bytes long (GGUF allows at most %zu)", nm, name.size(),
             kGgufMaxNameBytes);
    for (const Tensor& t : tensors_)
        if (t.name == name) fail("gguf writer: tensor '%s' is added twice", nm);
    if (n_dims < 1 || n_dims > kGgufMaxDims)
        fail("gguf writer: tensor '%s': n_dims = %d (must be 1 to %d)", nm, n_dims, kGgufMaxDims);
    if (!dtype_is_known(uint32_t(type))) fail("gguf writer: tensor '%s': unknown type id %u", nm, unsigned(type));
    Tensor t{name, type, n_dims, {1, 1, 1, 1}, 0, data, std::move(produce)};
    int64_t n_elements = 1;
    for (int d = 0; d < n_dims; d++) {
        if (ne[d] < 1) fail("gguf writer: tensor '%s': ne[%d] = %lld (must be at least 1)", nm, d, (long long)ne[d]);
        t.ne[d] = ne[d];
        if (__builtin_mul_overflow(n_elements, ne[d], &n_elements))
            fail("gguf writer: tensor '%s': element count overflows", nm);
    }
    const DTypeTraits& tr = dtype_traits(type);
    if (t.ne[0] % tr.block_size != 0)
        fail("gguf writer: tensor '%s': ne[0] = %lld is not a multiple of the %s block size %lld", nm,
             (long long)t.ne[0], tr.name, (long long)tr.block_size);
    if (!gguf_tensor_bytes(type, n_dims, t.ne, &t.nbytes)) fail("gguf writer: tensor '%s': byte size overflows", nm);
    tensors_.push_back(std::move(t));
}

// ---- output -----------------------------------------------------------------------------

void GgufWriter::write(const std::string& requested) const {
    const std::string path = replacement_target(requested);
    const std::string tmp = path + ".tmp";
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) fail("%s: cannot create %s: %s", path.c_str(), tmp.c_str(), std::strerror(errno));
    std::vector<char> buf(1 << 20);  // outlives every use of f, including fclose on error
    std::setvbuf(f, buf.data(), _IOFBF, buf.size());
    try {
        Out out{f, path};

        Bytes head;
        head.raw("GGUF", 4);
        head.put<uint32_t>(kGgufVersion);
        head.put<uint64_t>(tensors_.size());
        head.put<uint64_t>(kvs_.size());
        out.write(head.v);
        for (const Kv& kv : kvs_) out.write(kv.bytes);

        uint64_t offset = 0;  // each tensor starts aligned within the data section
        for (const Tensor& t : tensors_) {
            Bytes info;
            info.str(t.name);
            info.put<uint32_t>(uint32_t(t.n_dims));
            for (int d = 0; d < t.n_dims; d++) info.put<uint64_t>(uint64_t(t.ne[d]));
            info.put<uint32_t>(uint32_t(t.type));
            info.put<uint64_t>(offset);
            out.write(info.v);
            offset = gguf_align(offset + t.nbytes, alignment_);
        }
        out.pad_to(alignment_);

        for (const Tensor& t : tensors_) {
            if (t.data) {
                out.write(t.data, t.nbytes);
            } else {
                size_t got = 0;
                Emit emit = [&](const void* p, size_t n) {
                    if (n > t.nbytes - got)
                        fail("%s: tensor '%s': producer gave more than its %zu bytes", path.c_str(), t.name.c_str(),
                             t.nbytes);
                    out.write(p, n);
                    got += n;
                };
                t.produce(emit);
                if (got != t.nbytes)
                    fail("%s: tensor '%s': producer gave %zu bytes, expected %zu", path.c_str(), t.name.c_str(), got,
                         t.nbytes);
            }
            out.pad_to(alignment_);  // like ggml, pad after every tensor, the last one too
        }

        if (std::fflush(f) != 0 || fsync(fileno(f)) != 0)
            fail("%s: write failed: %s", path.c_str(), std::strerror(errno));
        FILE* done = f;
        f = nullptr;
        if (std::fclose(done) != 0) fail("%s: write failed: %s", path.c_str(), std::strerror(errno));
        if (std::rename(tmp.c_str(), path.c_str()) != 0)
            fail("%s: cannot rename %s into place: %s", path.c_str(), tmp.c_str(), std::strerror(errno));
    } catch (...) {
        if (f) std::fclose(f);
        std::remove(tmp.c_str());
        throw;
    }
}

} // namespace dd
