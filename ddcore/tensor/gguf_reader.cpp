// GGUF reader: maps the file, then validates every byte it will ever hand out. All reads go
// through a Cursor that refuses to step past the end, so a corrupt or truncated file can only
// produce a dd::Error, never an over-read.
#include "gguf.h"

#include <algorithm>
#include <cinttypes>
#include <cstring>
#include <limits>
#include <type_traits>

#include "error.h"
#include "gguf_format.h"

namespace dd {

std::string gguf_type_name(GgufType t) {
    switch (t) {
    case GgufType::U8: return "uint8";
    case GgufType::I8: return "int8";
    case GgufType::U16: return "uint16";
    case GgufType::I16: return "int16";
    case GgufType::U32: return "uint32";
    case GgufType::I32: return "int32";
    case GgufType::F32: return "float32";
    case GgufType::BOOL: return "bool";
    case GgufType::STR: return "string";
    case GgufType::ARR: return "array";
    case GgufType::U64: return "uint64";
    case GgufType::I64: return "int64";
    case GgufType::F64: return "float64";
    }
    return strfmt("type id %u", unsigned(t));
}

namespace {

// Bounded reader over [base, base + size). `where` names the item being read, for messages.
class Cursor {
public:
    Cursor(const uint8_t* base, size_t size, size_t pos, const std::string& path)
        : base_(base), size_(size), pos_(pos), path_(path) {}

    size_t pos() const { return pos_; }
    size_t remaining() const { return size_ - pos_; }
    std::string where;

    const uint8_t* take(size_t n, const char* field) {
        if (n > remaining())
            fail("%s: truncated: %s: %s needs %zu more bytes at offset %zu", path_.c_str(), where.c_str(),
                 field, n - remaining(), pos_);
        const uint8_t* p = base_ + pos_;
        pos_ += n;
        return p;
    }
    template <class T> T read(const char* field) {
        T v;
        std::memcpy(&v, take(sizeof(T), field), sizeof(T));
        return v;
    }
    // Length-prefixed string; a length beyond the whole file is reported as corrupt, one beyond
    // the remaining bytes as truncation.
    std::string read_string(const char* field) {
        uint64_t n = read<uint64_t>(field);
        if (n > size_)
            fail("%s: %s: %s length %" PRIu64 " is larger than the whole file (%zu bytes)", path_.c_str(),
                 where.c_str(), field, n, size_);
        const uint8_t* p = take(size_t(n), field);
        return n ? std::string(reinterpret_cast<const char*>(p), size_t(n)) : std::string();
    }
    [[noreturn]] void corrupt(const std::string& what) const {
        fail("%s: %s: %s", path_.c_str(), where.c_str(), what.c_str());
    }

private:
    const uint8_t* base_;
    size_t size_;
    size_t pos_;
    const std::string& path_;
};

// Names from a corrupt file may hold any bytes; keep messages one readable line.
std::string printable(const std::string& s) {
    std::string out;
    for (size_t i = 0; i < s.size() && i < 80; i++) {
        unsigned char c = static_cast<unsigned char>(s[i]);
        out += (c >= 0x20 && c < 0x7f) ? char(c) : '?';
    }
    if (s.size() > 80) out += "...";
    return out;
}

// Validates one value of type t at the cursor and steps over it.
void skip_value(Cursor& c, GgufType t, int depth, uint64_t file_size);

void skip_array_body(Cursor& c, GgufType et, uint64_t n, int depth, uint64_t file_size) {
    size_t fixed = gguf_fixed_size(et);
    if (fixed) {
        const uint8_t* p = c.take(size_t(n) * fixed, "array data");  // n * fixed <= file size
        if (et == GgufType::BOOL)
            for (uint64_t i = 0; i < n; i++)
                if (p[i] > 1) c.corrupt(strfmt("array element %" PRIu64 ": bool value %u (must be 0 or 1)", i, p[i]));
        return;
    }
    for (uint64_t i = 0; i < n; i++) skip_value(c, et, depth + 1, file_size);
}

// Reads an array's element type and count, checking both are possible in this file.
void read_array_header(Cursor& c, int depth, uint64_t file_size, GgufType* et, uint64_t* n) {
    if (depth >= kGgufMaxArrayDepth)
        c.corrupt(strfmt("arrays nested deeper than %d levels", kGgufMaxArrayDepth));
    uint32_t id = c.read<uint32_t>("array element type");
    if (!gguf_type_is_valid(id)) c.corrupt(strfmt("unknown array element type %u", id));
    *et = GgufType(id);
    *n = c.read<uint64_t>("array count");
    if (*n > file_size / gguf_min_size(*et))
        c.corrupt(strfmt("array count %" PRIu64 " of %s is impossible in a file of %" PRIu64 " bytes", *n,
                         gguf_type_name(*et).c_str(), file_size));
}

void skip_value(Cursor& c, GgufType t, int depth, uint64_t file_size) {
    if (t == GgufType::STR) {
        c.read_string("string");
    } else if (t == GgufType::ARR) {
        GgufType et;
        uint64_t n;
        read_array_header(c, depth, file_size, &et, &n);
        skip_array_body(c, et, n, depth, file_size);
    } else {
        const uint8_t* p = c.take(gguf_fixed_size(t), "value");
        if (t == GgufType::BOOL && *p > 1) c.corrupt(strfmt("bool value %u (must be 0 or 1)", *p));
    }
}

std::string escape_magic(const uint8_t* p) {
    std::string s;
    for (int i = 0; i < 4; i++) s += (p[i] >= 0x20 && p[i] < 0x7f) ? strfmt("%c", p[i]) : strfmt("\\x%02x", p[i]);
    return s;
}

// Sorts (name, index) pairs for lookup and rejects a name that appears twice, reporting the
// later of the two entries. `item` is "kv" or "tensor info", `noun` "key" or "tensor name".
void index_unique(std::vector<std::pair<std::string, size_t>>& idx, const std::string& path, const char* item,
                  const char* noun) {
    std::stable_sort(idx.begin(), idx.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (size_t i = 1; i < idx.size(); i++)
        if (idx[i].first == idx[i - 1].first)
            fail("%s: %s %zu: duplicate %s '%s' (already used by %s %zu)", path.c_str(), item, idx[i].second, noun,
                 printable(idx[i].first).c_str(), item, idx[i - 1].second);
}

constexpr size_t kMinKvBytes = 8 + 4 + 1;              // empty key, type, one-byte value
constexpr size_t kMinTensorInfoBytes = 8 + 1 + 4 + 8 + 4 + 8;  // 1-byte name, 1 dim

} // namespace

// ---- opening ----------------------------------------------------------------------------

std::unique_ptr<GgufFile> GgufFile::open(const std::string& path) { return parse_bytes(MappedFile(path), path); }

std::unique_ptr<GgufFile> GgufFile::open_memory(const void* data, size_t size, const std::string& name) {
    return parse_bytes(MappedFile::borrow(data, size), name);
}

std::unique_ptr<GgufFile> GgufFile::parse_bytes(MappedFile bytes, const std::string& name) {
    std::unique_ptr<GgufFile> f(new GgufFile());
    f->path_ = name;
    f->file_ = std::move(bytes);
    f->parse();
    return f;
}

GgufFile::~GgufFile() = default;

// ---- parsing ----------------------------------------------------------------------------

void GgufFile::parse() {
    const uint8_t* base = file_.data();
    const size_t size = file_.size();
    const char* path = path_.c_str();
    Cursor c(base, size, 0, path_);
    c.where = "header";
    const uint8_t* magic = c.take(4, "magic");
    if (std::memcmp(magic, "GGUF", 4) != 0)
        fail("%s: not a GGUF file: bad magic '%s' (expected 'GGUF')", path, escape_magic(magic).c_str());
    version_ = c.read<uint32_t>("version");
    if (version_ != 2 && version_ != 3) {
        if (__builtin_bswap32(version_) == 2 || __builtin_bswap32(version_) == 3)
            fail("%s: big-endian GGUF files are not supported", path);
        fail("%s: unsupported GGUF version %u (expected 3; 2 is also read)", path, version_);
    }
    uint64_t n_tensors = c.read<uint64_t>("tensor count");
    uint64_t n_kv = c.read<uint64_t>("metadata count");
    if (n_tensors > size / kMinTensorInfoBytes)
        fail("%s: header claims %" PRIu64 " tensors, impossible in a file of %zu bytes", path, n_tensors, size);
    if (n_kv > size / kMinKvBytes)
        fail("%s: header claims %" PRIu64 " metadata entries, impossible in a file of %zu bytes", path, n_kv, size);

    // Metadata: record each value's span; typed getters decode it later.
    kvs_.reserve(size_t(n_kv));
    for (uint64_t i = 0; i < n_kv; i++) {
        c.where = strfmt("kv %" PRIu64, i);
        GgufKv kv;
        kv.key = c.read_string("key");
        c.where = strfmt("kv %" PRIu64 " ('%s')", i, printable(kv.key).c_str());
        uint32_t id = c.read<uint32_t>("value type");
        if (!gguf_type_is_valid(id)) c.corrupt(strfmt("unknown value type %u", id));
        kv.type = kv.elem_type = GgufType(id);
        kv.count = 1;
        if (kv.type == GgufType::ARR) {
            read_array_header(c, 0, size, &kv.elem_type, &kv.count);
            size_t start = c.pos();
            skip_array_body(c, kv.elem_type, kv.count, 0, size);
            kv.data = base + start;
            kv.size = c.pos() - start;
        } else {
            size_t start = c.pos();
            skip_value(c, kv.type, 0, size);
            kv.data = base + start;
            kv.size = c.pos() - start;
        }
        kvs_.push_back(std::move(kv));
    }
    kv_index_.reserve(kvs_.size());
    for (size_t i = 0; i < kvs_.size(); i++) kv_index_.emplace_back(kvs_[i].key, i);
    index_unique(kv_index_, path_, "kv", "key");

    if (const GgufKv* a = find_kv(kKeyAlignment)) {
        if (a->type != GgufType::U32)
            fail("%s: %s has type %s, expected uint32", path, kKeyAlignment, gguf_type_name(a->type).c_str());
        uint32_t v;
        std::memcpy(&v, a->data, 4);
        if (v == 0 || (v & (v - 1)) != 0) fail("%s: %s = %u is not a power of two", path, kKeyAlignment, v);
        alignment_ = v;
    }

    // Tensor infos.
    tensors_.reserve(size_t(n_tensors));
    for (uint64_t i = 0; i < n_tensors; i++) {
        c.where = strfmt("tensor info %" PRIu64, i);
        GgufTensor t;
        uint64_t name_len = c.read<uint64_t>("name length");
        if (name_len == 0) c.corrupt("empty tensor name");
        if (name_len > kGgufMaxNameBytes)
            c.corrupt(strfmt("name is %" PRIu64 " bytes long (at most %zu allowed)", name_len, kGgufMaxNameBytes));
        t.name.assign(reinterpret_cast<const char*>(c.take(size_t(name_len), "name")), size_t(name_len));
        c.where = strfmt("tensor info %" PRIu64 " ('%s')", i, printable(t.name).c_str());
        uint32_t n_dims = c.read<uint32_t>("n_dims");
        if (n_dims < 1 || n_dims > uint32_t(kGgufMaxDims))
            c.corrupt(strfmt("n_dims = %u (must be 1 to %d)", n_dims, kGgufMaxDims));
        t.n_dims = int(n_dims);
        t.n_elements = 1;
        for (int d = 0; d < kGgufMaxDims; d++) t.ne[d] = 1;
        for (int d = 0; d < t.n_dims; d++) {
            std::string field = strfmt("ne[%d]", d);
            uint64_t ne = c.read<uint64_t>(field.c_str());
            if (ne == 0 || ne > uint64_t(std::numeric_limits<int64_t>::max()))
                c.corrupt(strfmt("ne[%d] = %" PRId64 " (every dimension must be at least 1)", d, int64_t(ne)));
            t.ne[d] = int64_t(ne);
            if (__builtin_mul_overflow(t.n_elements, t.ne[d], &t.n_elements))
                c.corrupt("element count overflows 64 bits");
        }
        uint32_t type_id = c.read<uint32_t>("type");
        if (!dtype_is_known(type_id)) c.corrupt(strfmt("unknown tensor type id %u", type_id));
        t.type = DType(type_id);
        const DTypeTraits& tr = dtype_traits(t.type);
        if (t.ne[0] % tr.block_size != 0)
            c.corrupt(strfmt("ne[0] = %" PRId64 " is not a multiple of the %s block size %" PRId64, t.ne[0], tr.name,
                             tr.block_size));
        if (!gguf_tensor_bytes(t.type, t.n_dims, t.ne, &t.nbytes)) c.corrupt("byte size overflows 64 bits");
        t.offset = c.read<uint64_t>("data offset");
        if (t.offset % alignment_ != 0)
            c.corrupt(strfmt("data offset %" PRIu64 " is not a multiple of the alignment %u", t.offset, alignment_));
        tensors_.push_back(std::move(t));
    }
    tensor_index_.reserve(tensors_.size());
    for (size_t i = 0; i < tensors_.size(); i++) tensor_index_.emplace_back(tensors_[i].name, i);
    index_unique(tensor_index_, path_, "tensor info", "tensor name");

    // Tensor data: inside the file, and no two tensors share a byte.
    data_offset_ = gguf_align(c.pos(), alignment_);
    for (GgufTensor& t : tensors_) {
        if (data_offset_ > size || t.offset > size - data_offset_ || t.nbytes > size - data_offset_ - t.offset)
            fail("%s: truncated or corrupt: tensor '%s' (%zu bytes at data offset %" PRIu64
                 ") lies outside the file (data section starts at %zu, file has %zu bytes)",
                 path, printable(t.name).c_str(), t.nbytes, t.offset, data_offset_, size);
        t.data = base + data_offset_ + t.offset;
    }
    std::vector<const GgufTensor*> by_offset;
    for (const GgufTensor& t : tensors_) by_offset.push_back(&t);
    std::sort(by_offset.begin(), by_offset.end(),
              [](const GgufTensor* a, const GgufTensor* b) { return a->offset < b->offset; });
    for (size_t i = 1; i < by_offset.size(); i++) {
        const GgufTensor& a = *by_offset[i - 1];
        const GgufTensor& b = *by_offset[i];
        if (a.offset + a.nbytes > b.offset)
            fail("%s: tensors '%s' and '%s' overlap (data offsets [%" PRIu64 ", %" PRIu64 ") and [%" PRIu64
                 ", %" PRIu64 "))",
                 path, printable(a.name).c_str(), printable(b.name).c_str(), a.offset, a.offset + a.nbytes,
                 b.offset, b.offset + b.nbytes);
    }
}

// ---- lookup -----------------------------------------------------------------------------

namespace {
const std::pair<std::string, size_t>* lookup(const std::vector<std::pair<std::string, size_t>>& idx,
                                             const std::string& name) {
    auto it = std::lower_bound(idx.begin(), idx.end(), name,
                               [](const std::pair<std::string, size_t>& e, const std::string& n) { return e.first < n; });
    return (it != idx.end() && it->first == name) ? &*it : nullptr;
}
} // namespace

const GgufKv* GgufFile::find_kv(const std::string& key) const {
    const auto* e = lookup(kv_index_, key);
    return e ? &kvs_[e->second] : nullptr;
}

const GgufKv& GgufFile::kv_or_throw(const std::string& key) const {
    const GgufKv* kv = find_kv(key);
    if (!kv) fail("%s: metadata key '%s' is missing", path_.c_str(), key.c_str());
    return *kv;
}

const GgufTensor* GgufFile::find_tensor(const std::string& name) const {
    const auto* e = lookup(tensor_index_, name);
    return e ? &tensors_[e->second] : nullptr;
}

const GgufTensor& GgufFile::tensor(const std::string& name) const {
    const GgufTensor* t = find_tensor(name);
    if (!t) fail("%s: tensor '%s' is missing", path_.c_str(), name.c_str());
    return *t;
}

// ---- typed getters ----------------------------------------------------------------------

namespace {

template <class T> struct Expect;  // the GGUF type we report as expected for T
template <> struct Expect<uint8_t> { static constexpr GgufType type = GgufType::U8; };
template <> struct Expect<int8_t> { static constexpr GgufType type = GgufType::I8; };
template <> struct Expect<uint16_t> { static constexpr GgufType type = GgufType::U16; };
template <> struct Expect<int16_t> { static constexpr GgufType type = GgufType::I16; };
template <> struct Expect<uint32_t> { static constexpr GgufType type = GgufType::U32; };
template <> struct Expect<int32_t> { static constexpr GgufType type = GgufType::I32; };
template <> struct Expect<uint64_t> { static constexpr GgufType type = GgufType::U64; };
template <> struct Expect<int64_t> { static constexpr GgufType type = GgufType::I64; };
template <> struct Expect<float> { static constexpr GgufType type = GgufType::F32; };
template <> struct Expect<double> { static constexpr GgufType type = GgufType::F64; };
template <> struct Expect<bool> { static constexpr GgufType type = GgufType::BOOL; };
template <> struct Expect<std::string> { static constexpr GgufType type = GgufType::STR; };

bool is_int_type(GgufType t) {
    switch (t) {
    case GgufType::U8: case GgufType::I8: case GgufType::U16: case GgufType::I16:
    case GgufType::U32: case GgufType::I32: case GgufType::U64: case GgufType::I64: return true;
    default: return false;
    }
}

// Decodes values of a validated entry; errors name the file and key.
struct Decoder {
    const std::string& path;
    const GgufKv& kv;
    Cursor cur;
    Decoder(const std::string& p, const GgufKv& k) : path(p), kv(k), cur(k.data, k.size, 0, p) {
        cur.where = "key '" + k.key + "'";
    }

    [[noreturn]] void mismatch(const std::string& expected) const {
        std::string actual = gguf_type_name(kv.type);
        if (kv.type == GgufType::ARR) actual += " of " + gguf_type_name(kv.elem_type);
        fail("%s: metadata key '%s' has type %s, expected %s", path.c_str(), kv.key.c_str(), actual.c_str(),
             expected.c_str());
    }

    template <class T> T one(GgufType t, const std::string& expected) {
        if constexpr (std::is_same_v<T, std::string>) {
            if (t != GgufType::STR) mismatch(expected);
            return cur.read_string("string");
        } else if constexpr (std::is_same_v<T, bool>) {
            if (t != GgufType::BOOL) mismatch(expected);
            return cur.read<uint8_t>("value") != 0;
        } else if constexpr (std::is_floating_point_v<T>) {
            if (t == GgufType::F32) return T(cur.read<float>("value"));
            if (t == GgufType::F64) return T(cur.read<double>("value"));
            mismatch(expected);
        } else {
            if (!is_int_type(t)) mismatch(expected);
            int64_t s = 0;
            uint64_t u = 0;
            bool is_signed = true;
            switch (t) {
            case GgufType::U8: u = cur.read<uint8_t>("value"); is_signed = false; break;
            case GgufType::U16: u = cur.read<uint16_t>("value"); is_signed = false; break;
            case GgufType::U32: u = cur.read<uint32_t>("value"); is_signed = false; break;
            case GgufType::U64: u = cur.read<uint64_t>("value"); is_signed = false; break;
            case GgufType::I8: s = cur.read<int8_t>("value"); break;
            case GgufType::I16: s = cur.read<int16_t>("value"); break;
            case GgufType::I32: s = cur.read<int32_t>("value"); break;
            default: s = cur.read<int64_t>("value"); break;
            }
            using L = std::numeric_limits<T>;
            bool fits = is_signed ? (s >= int64_t(L::min()) && (s < 0 || uint64_t(s) <= uint64_t(L::max())))
                                  : (u <= uint64_t(L::max()));
            if (!fits) {
                std::string v = is_signed ? strfmt("%" PRId64, s) : strfmt("%" PRIu64, u);
                fail("%s: metadata key '%s' value %s does not fit in %s", path.c_str(), kv.key.c_str(), v.c_str(),
                     gguf_type_name(Expect<T>::type).c_str());
            }
            return is_signed ? T(s) : T(u);
        }
    }
};

template <class T> struct Getter {
    static T get(Decoder& d) { return d.one<T>(d.kv.type, gguf_type_name(Expect<T>::type)); }
};

template <class E> struct Getter<std::vector<E>> {
    static std::vector<E> get(Decoder& d) {
        std::string expected = "array of " + gguf_type_name(Expect<E>::type);
        if (d.kv.type != GgufType::ARR) d.mismatch(expected);
        std::vector<E> out;
        out.reserve(size_t(d.kv.count));
        for (uint64_t i = 0; i < d.kv.count; i++) out.push_back(d.one<E>(d.kv.elem_type, expected));
        return out;
    }
};

template <> struct Getter<std::vector<std::vector<std::string>>> {
    static std::vector<std::vector<std::string>> get(Decoder& d) {
        const char* expected = "array of array of string";
        if (d.kv.type != GgufType::ARR || d.kv.elem_type != GgufType::ARR) d.mismatch(expected);
        std::vector<std::vector<std::string>> out;
        for (uint64_t i = 0; i < d.kv.count; i++) {
            uint32_t et = d.cur.read<uint32_t>("array element type");
            uint64_t n = d.cur.read<uint64_t>("array count");
            if (GgufType(et) != GgufType::STR)
                fail("%s: metadata key '%s' element %" PRIu64 " is an array of %s, expected array of string",
                     d.path.c_str(), d.kv.key.c_str(), i, gguf_type_name(GgufType(et)).c_str());
            std::vector<std::string> inner;
            for (uint64_t j = 0; j < n; j++) inner.push_back(d.cur.read_string("string"));
            out.push_back(std::move(inner));
        }
        return out;
    }
};

} // namespace

template <class T> T GgufFile::get(const std::string& key) const {
    Decoder d(path_, kv_or_throw(key));
    return Getter<T>::get(d);
}

#define DD_GGUF_GET(T) template T GgufFile::get<T>(const std::string&) const;
#define DD_GGUF_GET_BOTH(T) DD_GGUF_GET(T) DD_GGUF_GET(std::vector<T>)
DD_GGUF_GET_BOTH(uint8_t)
DD_GGUF_GET_BOTH(int8_t)
DD_GGUF_GET_BOTH(uint16_t)
DD_GGUF_GET_BOTH(int16_t)
DD_GGUF_GET_BOTH(uint32_t)
DD_GGUF_GET_BOTH(int32_t)
DD_GGUF_GET_BOTH(uint64_t)
DD_GGUF_GET_BOTH(int64_t)
DD_GGUF_GET_BOTH(float)
DD_GGUF_GET_BOTH(double)
DD_GGUF_GET_BOTH(bool)
DD_GGUF_GET_BOTH(std::string)
DD_GGUF_GET(std::vector<std::vector<std::string>>)
#undef DD_GGUF_GET_BOTH
#undef DD_GGUF_GET

// ---- dump -------------------------------------------------------------------------------

namespace {

std::string quote(const std::string& s) {
    std::string out = "\"";
    for (unsigned char ch : s) {
        if (ch == '"' || ch == '\\') out += strfmt("\\%c", ch);
        else if (ch < 0x20 || ch == 0x7f) out += strfmt("\\x%02x", ch);
        else out += char(ch);
    }
    return out + "\"";
}

std::string scalar_to_string(Cursor& c, GgufType t) {
    switch (t) {
    case GgufType::U8: return strfmt("%u", unsigned(c.read<uint8_t>("value")));
    case GgufType::I8: return strfmt("%d", int(c.read<int8_t>("value")));
    case GgufType::U16: return strfmt("%u", unsigned(c.read<uint16_t>("value")));
    case GgufType::I16: return strfmt("%d", int(c.read<int16_t>("value")));
    case GgufType::U32: return strfmt("%" PRIu32, c.read<uint32_t>("value"));
    case GgufType::I32: return strfmt("%" PRId32, c.read<int32_t>("value"));
    case GgufType::U64: return strfmt("%" PRIu64, c.read<uint64_t>("value"));
    case GgufType::I64: return strfmt("%" PRId64, c.read<int64_t>("value"));
    case GgufType::F32: return strfmt("%.9g", double(c.read<float>("value")));
    case GgufType::F64: return strfmt("%.17g", c.read<double>("value"));
    case GgufType::BOOL: return c.read<uint8_t>("value") ? "true" : "false";
    case GgufType::STR: return quote(c.read_string("string"));
    case GgufType::ARR: break;
    }
    return "?";
}

std::string array_to_string(Cursor& c, GgufType et, uint64_t n, size_t max_items);

std::string value_string(Cursor& c, GgufType t, size_t max_items) {
    if (t != GgufType::ARR) return scalar_to_string(c, t);
    GgufType et = GgufType(c.read<uint32_t>("array element type"));
    uint64_t n = c.read<uint64_t>("array count");
    return array_to_string(c, et, n, max_items);
}

std::string array_to_string(Cursor& c, GgufType et, uint64_t n, size_t max_items) {
    std::string out = "[";
    for (uint64_t i = 0; i < n; i++) {
        if (i == max_items) {
            out += strfmt(", ... (%" PRIu64 " items)", n);
            break;  // the rest is never read: the entry's span bounds everything anyway
        }
        if (i) out += ", ";
        out += value_string(c, et, max_items);
    }
    return out + "]";
}

} // namespace

std::string GgufFile::value_to_string(const GgufKv& kv, size_t max_items) const {
    Cursor c(kv.data, kv.size, 0, path_);
    c.where = "key '" + kv.key + "'";
    if (kv.type == GgufType::ARR) return array_to_string(c, kv.elem_type, kv.count, max_items);
    return value_string(c, kv.type, max_items);
}

} // namespace dd
