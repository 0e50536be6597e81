#include "pipeline/lidar_io.h"

#include <charconv>
#include <cmath>
#include <cstring>
#include <limits>

#include "pipeline/file_util.h"
#include "pipeline/image_io.h"
#include "tensor/error.h"

namespace dd {

bool point_format_from_name(const std::string& name, PointFormat* out) {
    if (name == "nuscenes_pcd_bin") *out = PointFormat::NuscenesPcdBin;
    else if (name == "kitti_bin") *out = PointFormat::KittiBin;
    else if (name == "ply") *out = PointFormat::Ply;
    else if (name == "npy") *out = PointFormat::Npy;
    else return false;
    return true;
}

const char* point_format_name(PointFormat f) {
    switch (f) {
    case PointFormat::NuscenesPcdBin: return "nuscenes_pcd_bin";
    case PointFormat::KittiBin: return "kitti_bin";
    case PointFormat::Ply: return "ply";
    case PointFormat::Npy: return "npy";
    }
    return "?";
}

bool depth_format_from_name(const std::string& name, DepthFormat* out) {
    if (name == "png16") *out = DepthFormat::Png16;
    else if (name == "npy") *out = DepthFormat::Npy;
    else return false;
    return true;
}

namespace {

void check_points_finite(const std::vector<float>& xyz, const std::string& name) {
    for (size_t i = 0; i < xyz.size(); ++i)
        if (!std::isfinite(xyz[i]))
            fail("%s: point %zu has a non-finite %c coordinate", name.c_str(), i / 3, "xyz"[i % 3]);
}

// Float32 records of `fields` values, x y z first (nuScenes .pcd.bin, KITTI .bin).
std::vector<float> parse_float_records(const uint8_t* data, size_t size, int fields, const char* format,
                                       const std::string& name) {
    const size_t rec = size_t(fields) * 4;
    if (size % rec != 0)
        fail("%s: size %zu bytes is not a multiple of the %zu-byte %s record (%d float32 per point)", name.c_str(),
             size, rec, format, fields);
    const size_t n = size / rec;
    std::vector<float> xyz(n * 3);
    for (size_t i = 0; i < n; ++i) std::memcpy(&xyz[i * 3], data + i * rec, 12);
    return xyz;
}

// ---- NPY -------------------------------------------------------------------------------------

struct Npy {
    std::vector<int64_t> shape;
    bool fortran = false;
    bool f64 = false;
    bool big_endian = false;
    const uint8_t* data = nullptr;
    size_t count = 0;
    double at(size_t i) const {  // element i in storage order
        uint8_t b[8];
        const size_t w = f64 ? 8 : 4;
        std::memcpy(b, data + i * w, w);
        if (big_endian)
            for (size_t k = 0; k < w / 2; ++k) std::swap(b[k], b[w - 1 - k]);
        if (f64) {
            double d;
            std::memcpy(&d, b, 8);
            return d;
        }
        float f;
        std::memcpy(&f, b, 4);
        return f;
    }
};

// The value text after 'key': in the header dict (empty if absent).
std::string npy_field(const std::string& header, const std::string& key) {
    size_t p = header.find("'" + key + "'");
    if (p == std::string::npos) p = header.find("\"" + key + "\"");
    if (p == std::string::npos) return {};
    p = header.find(':', p + key.size() + 2);
    if (p == std::string::npos) return {};
    ++p;
    while (p < header.size() && header[p] == ' ') ++p;
    if (p >= header.size()) return {};
    if (header[p] == '(') {
        const size_t e = header.find(')', p);
        return e == std::string::npos ? std::string() : header.substr(p, e - p + 1);
    }
    if (header[p] == '\'' || header[p] == '"') {
        const size_t e = header.find(header[p], p + 1);
        return e == std::string::npos ? std::string() : header.substr(p + 1, e - p - 1);
    }
    size_t e = p;
    while (e < header.size() && header[e] != ',' && header[e] != '}' && header[e] != ' ') ++e;
    return header.substr(p, e - p);
}

Npy parse_npy(const uint8_t* data, size_t size, const std::string& name) {
    static const uint8_t magic[6] = {0x93, 'N', 'U', 'M', 'P', 'Y'};
    if (size < 10 || std::memcmp(data, magic, 6) != 0) fail("%s: not a NumPy .npy file (bad magic)", name.c_str());
    const int major = data[6];
    size_t header_len, offset;
    if (major == 1) {
        header_len = size_t(data[8]) | size_t(data[9]) << 8;
        offset = 10;
    } else if (major == 2 || major == 3) {
        if (size < 12) fail("%s: truncated .npy header", name.c_str());
        header_len = size_t(data[8]) | size_t(data[9]) << 8 | size_t(data[10]) << 16 | size_t(data[11]) << 24;
        offset = 12;
    } else {
        fail("%s: unsupported .npy format version %d", name.c_str(), major);
    }
    if (header_len > size - offset) fail("%s: truncated .npy header", name.c_str());
    const std::string header(reinterpret_cast<const char*>(data + offset), header_len);
    Npy a;
    const std::string descr = npy_field(header, "descr");
    if (descr == "<f4" || descr == "=f4") a.f64 = false;
    else if (descr == "<f8" || descr == "=f8") a.f64 = true;
    else if (descr == ">f4") a.f64 = false, a.big_endian = true;
    else if (descr == ">f8") a.f64 = true, a.big_endian = true;
    else fail("%s: expected float32 or float64 data, got dtype '%s'", name.c_str(), descr.c_str());
    const std::string fortran = npy_field(header, "fortran_order");
    if (fortran == "True") a.fortran = true;
    else if (fortran != "False") fail("%s: .npy header has no valid 'fortran_order'", name.c_str());
    const std::string shape = npy_field(header, "shape");
    if (shape.size() < 2 || shape.front() != '(') fail("%s: .npy header has no valid 'shape'", name.c_str());
    size_t count = 1;
    const char* p = shape.data() + 1;
    const char* end = shape.data() + shape.size() - 1;  // the ')'
    while (p < end) {
        while (p < end && (*p == ' ' || *p == ',')) ++p;
        if (p >= end) break;
        int64_t dim = -1;
        const auto r = std::from_chars(p, end, dim);
        if (r.ec != std::errc() || dim < 0) fail("%s: .npy header has an invalid shape %s", name.c_str(), shape.c_str());
        p = r.ptr;
        if (*p == 'L') ++p;  // Python 2 long suffix
        a.shape.push_back(dim);
        if (dim != 0 && count > std::numeric_limits<size_t>::max() / 16 / size_t(dim))
            fail("%s: .npy shape %s is too large", name.c_str(), shape.c_str());
        count *= size_t(dim);
    }
    a.count = count;
    const size_t width = a.f64 ? 8 : 4, body = size - offset - header_len;
    if (body != count * width)
        fail("%s: .npy data has %zu bytes, shape %s of %s needs %zu", name.c_str(), body, shape.c_str(),
             a.f64 ? "float64" : "float32", count * width);
    a.data = data + offset + header_len;
    return a;
}

std::string shape_str(const std::vector<int64_t>& s) {
    std::string r = "(";
    for (size_t i = 0; i < s.size(); ++i) r += (i ? ", " : "") + std::to_string(s[i]);
    return r + (s.size() == 1 ? ",)" : ")");
}

std::vector<float> parse_points_npy(const uint8_t* data, size_t size, const std::string& name) {
    const Npy a = parse_npy(data, size, name);
    if (a.shape.size() != 2 || a.shape[1] < 3)
        fail("%s: expected point array of shape (N, 3) (or (N, C), C >= 3), got %s", name.c_str(),
             shape_str(a.shape).c_str());
    const size_t n = size_t(a.shape[0]), c = size_t(a.shape[1]);
    std::vector<float> xyz(n * 3);
    for (size_t i = 0; i < n; ++i)
        for (size_t k = 0; k < 3; ++k) xyz[i * 3 + k] = float(a.at(a.fortran ? k * n + i : i * c + k));
    return xyz;
}

// ---- PLY -------------------------------------------------------------------------------------

enum class PlyType { I8, U8, I16, U16, I32, U32, F32, F64 };

bool ply_type(const std::string& s, PlyType* t) {
    if (s == "char" || s == "int8") *t = PlyType::I8;
    else if (s == "uchar" || s == "uint8") *t = PlyType::U8;
    else if (s == "short" || s == "int16") *t = PlyType::I16;
    else if (s == "ushort" || s == "uint16") *t = PlyType::U16;
    else if (s == "int" || s == "int32") *t = PlyType::I32;
    else if (s == "uint" || s == "uint32") *t = PlyType::U32;
    else if (s == "float" || s == "float32") *t = PlyType::F32;
    else if (s == "double" || s == "float64") *t = PlyType::F64;
    else return false;
    return true;
}

size_t ply_size(PlyType t) {
    switch (t) {
    case PlyType::I8: case PlyType::U8: return 1;
    case PlyType::I16: case PlyType::U16: return 2;
    case PlyType::I32: case PlyType::U32: case PlyType::F32: return 4;
    case PlyType::F64: return 8;
    }
    return 1;
}

struct PlyProperty {
    std::string name;
    PlyType type = PlyType::F32;
    bool is_list = false;
    PlyType count_type = PlyType::U8;
};

struct PlyElement {
    std::string name;
    uint64_t count = 0;
    std::vector<PlyProperty> props;
};

enum class PlyEncoding { Ascii, Little, Big };

// Binary cursor with bounds checks.
struct Reader {
    const uint8_t* p;
    const uint8_t* end;
    bool big;
    const std::string& name;
    double read(PlyType t) {
        const size_t w = ply_size(t);
        if (size_t(end - p) < w) fail("%s: PLY data is truncated", name.c_str());
        uint8_t b[8];
        std::memcpy(b, p, w);
        p += w;
        if (big)
            for (size_t k = 0; k < w / 2; ++k) std::swap(b[k], b[w - 1 - k]);
        switch (t) {
        case PlyType::I8: { int8_t v; std::memcpy(&v, b, 1); return v; }
        case PlyType::U8: return b[0];
        case PlyType::I16: { int16_t v; std::memcpy(&v, b, 2); return v; }
        case PlyType::U16: { uint16_t v; std::memcpy(&v, b, 2); return v; }
        case PlyType::I32: { int32_t v; std::memcpy(&v, b, 4); return v; }
        case PlyType::U32: { uint32_t v; std::memcpy(&v, b, 4); return v; }
        case PlyType::F32: { float v; std::memcpy(&v, b, 4); return v; }
        case PlyType::F64: { double v; std::memcpy(&v, b, 8); return v; }
        }
        return 0;
    }
    void skip(uint64_t n) {
        if (uint64_t(end - p) < n) fail("%s: PLY data is truncated", name.c_str());
        p += n;
    }
};

// Whitespace-separated tokens of an ASCII PLY body.
struct Tokens {
    const char* p;
    const char* end;
    const std::string& name;
    double next() {
        while (p < end && (*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) ++p;
        if (p >= end) fail("%s: PLY data is truncated (fewer values than the header declares)", name.c_str());
        const char* s = p;
        while (p < end && !(*p == ' ' || *p == '\t' || *p == '\n' || *p == '\r')) ++p;
        double v = 0;
        const char* q = s;
        if (*q == '+') ++q;  // from_chars does not take a leading '+'
        const auto r = std::from_chars(q, p, v);
        if (r.ec == std::errc::result_out_of_range) return std::numeric_limits<double>::infinity();
        if (r.ec != std::errc() || r.ptr != p)
            fail("%s: PLY value \"%.*s\" is not a number", name.c_str(), int(std::min<ptrdiff_t>(p - s, 32)), s);
        return v;
    }
};

std::vector<float> parse_points_ply(const uint8_t* data, size_t size, const std::string& name) {
    const char* text = reinterpret_cast<const char*>(data);
    size_t pos = 0;
    auto next_line = [&](std::string* line) {
        if (pos >= size) return false;
        const void* nl = std::memchr(text + pos, '\n', size - pos);
        const size_t e = nl ? size_t(static_cast<const char*>(nl) - text) : size;
        *line = std::string(text + pos, e - pos);
        if (!line->empty() && line->back() == '\r') line->pop_back();
        pos = nl ? e + 1 : size;
        return true;
    };
    auto words = [](const std::string& line) {
        std::vector<std::string> w;
        size_t i = 0;
        while (i < line.size()) {
            while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
            size_t j = i;
            while (j < line.size() && line[j] != ' ' && line[j] != '\t') ++j;
            if (j > i) w.push_back(line.substr(i, j - i));
            i = j;
        }
        return w;
    };
    std::string line;
    if (!next_line(&line) || line != "ply") fail("%s: not a PLY file (first line is not \"ply\")", name.c_str());
    PlyEncoding enc = PlyEncoding::Ascii;
    bool have_format = false, ended = false;
    std::vector<PlyElement> elements;
    while (next_line(&line)) {
        const std::vector<std::string> w = words(line);
        if (w.empty() || w[0] == "comment" || w[0] == "obj_info") continue;
        if (w[0] == "end_header") {
            ended = true;
            break;
        }
        if (w[0] == "format") {
            if (w.size() < 2) fail("%s: PLY format line is incomplete", name.c_str());
            if (w[1] == "ascii") enc = PlyEncoding::Ascii;
            else if (w[1] == "binary_little_endian") enc = PlyEncoding::Little;
            else if (w[1] == "binary_big_endian") enc = PlyEncoding::Big;
            else fail("%s: unknown PLY format \"%s\"", name.c_str(), w[1].c_str());
            have_format = true;
        } else if (w[0] == "element") {
            if (w.size() != 3) fail("%s: PLY element line must be \"element NAME COUNT\"", name.c_str());
            PlyElement e;
            e.name = w[1];
            const auto r = std::from_chars(w[2].data(), w[2].data() + w[2].size(), e.count);
            if (r.ec != std::errc() || r.ptr != w[2].data() + w[2].size())
                fail("%s: PLY element %s has an invalid count \"%s\"", name.c_str(), w[1].c_str(), w[2].c_str());
            elements.push_back(e);
        } else if (w[0] == "property") {
            if (elements.empty()) fail("%s: PLY property before any element", name.c_str());
            PlyProperty pr;
            if (w.size() == 5 && w[1] == "list") {
                pr.is_list = true;
                if (!ply_type(w[2], &pr.count_type) || !ply_type(w[3], &pr.type))
                    fail("%s: PLY list property %s has an unknown type", name.c_str(), w[4].c_str());
                if (pr.count_type == PlyType::F32 || pr.count_type == PlyType::F64)
                    fail("%s: PLY list property %s has a non-integer count type", name.c_str(), w[4].c_str());
                pr.name = w[4];
            } else if (w.size() == 3) {
                if (!ply_type(w[1], &pr.type))
                    fail("%s: PLY property %s has unknown type \"%s\"", name.c_str(), w[2].c_str(), w[1].c_str());
                pr.name = w[2];
            } else {
                fail("%s: malformed PLY property line \"%.64s\"", name.c_str(), line.c_str());
            }
            elements.back().props.push_back(pr);
        } else {
            fail("%s: unexpected PLY header line \"%.64s\"", name.c_str(), line.c_str());
        }
    }
    if (!ended) fail("%s: PLY header has no end_header", name.c_str());
    if (!have_format) fail("%s: PLY header has no format line", name.c_str());

    const uint8_t* body = data + pos;
    const size_t body_size = size - pos;
    Reader rd{body, data + size, enc == PlyEncoding::Big, name};
    Tokens tk{reinterpret_cast<const char*>(body), text + size, name};
    auto value = [&](PlyType t) { return enc == PlyEncoding::Ascii ? tk.next() : rd.read(t); };

    for (const PlyElement& e : elements) {
        const bool vertex = e.name == "vertex";
        int ix = -1, iy = -1, iz = -1;
        size_t fixed = 0;
        bool has_list = false;
        for (size_t k = 0; k < e.props.size(); ++k) {
            const PlyProperty& pr = e.props[k];
            has_list |= pr.is_list;
            fixed += ply_size(pr.type);
            if (vertex && !pr.is_list) {
                if (pr.name == "x") ix = int(k);
                if (pr.name == "y") iy = int(k);
                if (pr.name == "z") iz = int(k);
            }
        }
        if (vertex && (ix < 0 || iy < 0 || iz < 0))
            fail("%s: PLY vertex element has no x, y and z properties", name.c_str());
        // Refuse impossible counts before allocating: a binary record takes >= 1 byte, an ASCII
        // value >= 2 (digit + separator).
        const uint64_t per = enc == PlyEncoding::Ascii ? 2 * std::max<size_t>(e.props.size(), 1) : std::max<size_t>(fixed, 1);
        if (e.props.empty()) continue;  // nothing stored per entry
        if (e.count > body_size / per + 1)
            fail("%s: PLY data is truncated (element %s declares %llu entries)", name.c_str(), e.name.c_str(),
                 (unsigned long long)e.count);
        if (!vertex && enc != PlyEncoding::Ascii && !has_list) {
            if (fixed != 0 && e.count > std::numeric_limits<uint64_t>::max() / fixed)
                fail("%s: PLY data is truncated (element %s declares %llu entries)", name.c_str(), e.name.c_str(),
                     (unsigned long long)e.count);
            rd.skip(e.count * fixed);
            continue;
        }
        std::vector<float> xyz;
        if (vertex) xyz.resize(size_t(e.count) * 3);
        double vals[3] = {0, 0, 0};
        for (uint64_t i = 0; i < e.count; ++i) {
            for (size_t k = 0; k < e.props.size(); ++k) {
                const PlyProperty& pr = e.props[k];
                if (pr.is_list) {
                    const double n = value(pr.count_type);
                    if (!(n >= 0) || n > double(body_size))
                        fail("%s: PLY list %s has an invalid length", name.c_str(), pr.name.c_str());
                    for (uint64_t j = 0; j < uint64_t(n); ++j) value(pr.type);
                    continue;
                }
                const double v = value(pr.type);
                if (int(k) == ix) vals[0] = v;
                else if (int(k) == iy) vals[1] = v;
                else if (int(k) == iz) vals[2] = v;
            }
            if (vertex)
                for (int c = 0; c < 3; ++c) xyz[size_t(i) * 3 + c] = float(vals[c]);
        }
        if (vertex) return xyz;
    }
    fail("%s: PLY file has no vertex element", name.c_str());
}

DepthMap depth_from_values(int width, int height, std::vector<float> v, const std::string& name) {
    for (size_t i = 0; i < v.size(); ++i)
        if (!std::isfinite(v[i]) || v[i] < 0)
            fail("%s: depth at row %zu, column %zu is %s (expected a finite value >= 0, 0 = none)", name.c_str(),
                 i / size_t(width), i % size_t(width), std::isfinite(v[i]) ? "negative" : "not finite");
    DepthMap m;
    m.width = width;
    m.height = height;
    m.depth = std::move(v);
    return m;
}

} // namespace

std::vector<float> parse_points(const uint8_t* data, size_t size, PointFormat format, const std::string& name) {
    std::vector<float> xyz;
    switch (format) {
    case PointFormat::NuscenesPcdBin: xyz = parse_float_records(data, size, 5, "nuscenes_pcd_bin", name); break;
    case PointFormat::KittiBin: xyz = parse_float_records(data, size, 4, "kitti_bin", name); break;
    case PointFormat::Ply: xyz = parse_points_ply(data, size, name); break;
    case PointFormat::Npy: xyz = parse_points_npy(data, size, name); break;
    }
    check_points_finite(xyz, name);
    return xyz;
}

std::vector<float> read_points(const std::string& path, PointFormat format) {
    const std::vector<uint8_t> bytes = read_file_bytes(path);
    return parse_points(bytes.data(), bytes.size(), format, path);
}

DepthMap parse_depth_npy(const uint8_t* data, size_t size, float scale, const std::string& name) {
    const Npy a = parse_npy(data, size, name);
    if (a.shape.size() != 2 || a.shape[0] <= 0 || a.shape[1] <= 0 || a.shape[0] > INT32_MAX || a.shape[1] > INT32_MAX)
        fail("%s: expected a depth map of shape (H, W), got %s", name.c_str(), shape_str(a.shape).c_str());
    const size_t h = size_t(a.shape[0]), w = size_t(a.shape[1]);
    std::vector<float> v(h * w);
    for (size_t r = 0; r < h; ++r)
        for (size_t c = 0; c < w; ++c) v[r * w + c] = float(a.at(a.fortran ? c * h + r : r * w + c) * scale);
    return depth_from_values(int(w), int(h), std::move(v), name);
}

DepthMap read_depth_map(const std::string& path, DepthFormat format, float scale) {
    if (!std::isfinite(scale) || !(scale > 0)) fail("%s: depth scale must be a positive number, got %g", path.c_str(), scale);
    const std::vector<uint8_t> bytes = read_file_bytes(path);
    if (format == DepthFormat::Npy) return parse_depth_npy(bytes.data(), bytes.size(), scale, path);
    const Image16 img = decode_png_gray16(bytes.data(), bytes.size(), path);
    std::vector<float> v(img.pixels.size());
    for (size_t i = 0; i < v.size(); ++i) v[i] = float(img.pixels[i]) * scale;
    return depth_from_values(img.width, img.height, std::move(v), path);
}

} // namespace dd
