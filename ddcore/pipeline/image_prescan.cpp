#include "pipeline/image_prescan.h"

#include <algorithm>
#include <cstring>
#include <vector>

#include "pipeline/deflate_check.h"
#include "tensor/error.h"

namespace dd {

namespace {

// Bytes as stb's reader returns them: 0 past the end.
struct Bytes {
    const uint8_t* d;
    size_t n;
    unsigned at(size_t i) const { return i < n ? d[i] : 0u; }
    unsigned be16(size_t i) const { return at(i) << 8 | at(i + 1); }
};

// What the segments so far have set up for the scans that follow.
struct JpegState {
    unsigned dc_tables = 0, ac_tables = 0;  // bit t set: Huffman table t of that class is defined
    unsigned quant_tables = 0;              // bit t set: quantisation table t is defined
    bool frame = false, progressive = false;
    bool scanned = false;                   // a scan header has been seen
    // The frame's components (stb takes at most 4): id, quantisation table, whether a scan
    // decodes it (for a progressive frame: a first DC pass).
    unsigned components = 0, id[4] = {}, quant[4] = {};
    bool decoded[4] = {};
    // For the restart check: the frame's size and sampling factors, the interval in force.
    unsigned width = 0, height = 0, h[4] = {}, v[4] = {}, h_max = 0, v_max = 0;
    unsigned restart_interval = 0;  // MCUs between restart markers (DRI); 0: none
    // The scan whose entropy-coded data the walk is in: where it starts, its MCUs and the
    // restart markers seen so far.
    bool in_scan = false;
    size_t scan_at = 0;
    unsigned long scan_mcus = 0, restarts_seen = 0;
};

// DHT at `at` (its marker), tables read on while the length field says bytes remain, as stb
// does (it reads a table's symbols before it checks the length).
std::string huffman_fault(const Bytes& b, size_t at, JpegState& st) {
    long left = long(b.be16(at + 2)) - 2;
    for (size_t p = at + 4; left > 0;) {
        const unsigned cls = b.at(p) >> 4, id = b.at(p) & 15;
        if (cls > 1 || id > 3) return "";  // stb refuses the table
        unsigned codes = 0;
        for (int i = 0; i < 16; ++i) codes += b.at(p + 1 + i);
        if (codes > 256)
            return strfmt("corrupt JPEG (the Huffman table at offset %zu defines %u codes; a table holds at most 256)",
                          p, codes);
        (cls == 0 ? st.dc_tables : st.ac_tables) |= 1u << id;
        p += 17 + codes;
        left -= 17 + long(codes);
    }
    return "";
}

// DQT at `at`: tables of 64 one- or two-byte entries, read as stb reads them.
void note_quant_tables(const Bytes& b, size_t at, JpegState& st) {
    long left = long(b.be16(at + 2)) - 2;
    for (size_t p = at + 4; left > 0;) {
        const unsigned wide = b.at(p) >> 4, id = b.at(p) & 15;
        if (wide > 1 || id > 3) return;  // stb refuses the table
        st.quant_tables |= 1u << id;
        p += wide ? 129 : 65;
        left -= wide ? 129 : 65;
    }
}

// SOF0/1/2 at `at`: precision, height, width, component count, then (id, H << 4 | V, table).
void note_frame(const Bytes& b, size_t at, bool progressive, JpegState& st) {
    st.frame = true;
    st.progressive = progressive;
    st.height = b.be16(at + 5);
    st.width = b.be16(at + 7);
    st.components = std::min(b.at(at + 9), 4u);  // stb refuses more
    st.h_max = st.v_max = 0;
    for (unsigned c = 0; c < st.components; ++c) {
        st.id[c] = b.at(at + 10 + 3 * c);
        st.h[c] = b.at(at + 11 + 3 * c) >> 4;
        st.v[c] = b.at(at + 11 + 3 * c) & 15;
        st.h_max = std::max(st.h_max, st.h[c]);
        st.v_max = std::max(st.v_max, st.v[c]);
        st.quant[c] = b.at(at + 12 + 3 * c);
        st.decoded[c] = false;
    }
}

// The MCUs of a scan as stb counts them: a one-component scan codes that component's 8 x 8
// blocks one by one, an interleaved scan codes MCUs of H_max x V_max blocks.
unsigned long scan_mcus(const JpegState& st, unsigned count, size_t first_component) {
    if (st.h_max == 0 || st.v_max == 0) return 0;  // stb refuses such a frame
    const unsigned long w = st.width, h = st.height;
    if (count == 1) {
        const unsigned long x = (w * st.h[first_component] + st.h_max - 1) / st.h_max;
        const unsigned long y = (h * st.v[first_component] + st.v_max - 1) / st.v_max;
        return ((x + 7) / 8) * ((y + 7) / 8);
    }
    return ((w + 8 * st.h_max - 1) / (8 * st.h_max)) * ((h + 8 * st.v_max - 1) / (8 * st.v_max));
}

// SOS at `at`: component count, (id, DC << 4 | AC table) each, then Ss, Se, Ah << 4 | Al. A
// baseline scan decodes with both tables; a progressive DC scan only the DC table (and its
// refinements none), a progressive AC scan only the AC table. stb reads the quantisation
// tables of the scan's components as they are then (libjpeg refuses a missing one too).
std::string scan_fault(const Bytes& b, size_t at, JpegState& st) {
    const unsigned count = b.at(at + 4);
    const size_t tail = at + 5 + 2 * size_t(count);
    const bool dc_scan = b.at(tail) == 0, first_pass = (b.at(tail + 2) >> 4) == 0;
    const bool uses_dc = !st.progressive || (dc_scan && first_pass);
    const bool uses_ac = !st.progressive || !dc_scan;
    size_t first_component = 0;
    for (unsigned c = 0; c < count; ++c) {
        const unsigned id = b.at(at + 5 + 2 * c), dc = b.at(at + 6 + 2 * c) >> 4, ac = b.at(at + 6 + 2 * c) & 15;
        if (dc > 3 || ac > 3) return "";  // stb refuses the scan
        if (uses_dc && !(st.dc_tables >> dc & 1u))
            return strfmt("corrupt JPEG (the scan at offset %zu uses DC Huffman table %u, which no DHT segment before it defines)",
                          at, dc);
        if (uses_ac && !(st.ac_tables >> ac & 1u))
            return strfmt("corrupt JPEG (the scan at offset %zu uses AC Huffman table %u, which no DHT segment before it defines)",
                          at, ac);
        const unsigned* in_frame = std::find(st.id, st.id + st.components, id);
        if (in_frame == st.id + st.components) return "";  // stb refuses the scan
        const size_t k = size_t(in_frame - st.id);
        if (c == 0) first_component = k;
        if (st.quant[k] > 3) return "";  // stb refuses the frame
        if (!(st.quant_tables >> st.quant[k] & 1u))
            return strfmt("corrupt JPEG (the scan at offset %zu uses quantisation table %u, which no DQT segment before it "
                          "defines)",
                          at, st.quant[k]);
        if (uses_dc) st.decoded[k] = true;  // its DC pass is what makes a component whole
    }
    st.in_scan = true;
    st.scan_at = at;
    st.scan_mcus = scan_mcus(st, count, first_component);
    st.restarts_seen = 0;
    return "";
}

// At the marker that ends a scan's entropy-coded data.
std::string restart_fault(JpegState& st) {
    if (!st.in_scan) return "";
    st.in_scan = false;
    // A marker after every interval but the last (no DRI segment can come inside a scan).
    const unsigned long needed = st.restart_interval && st.scan_mcus ? (st.scan_mcus - 1) / st.restart_interval : 0;
    if (st.restarts_seen >= needed) return "";
    return strfmt("corrupt JPEG (the scan at offset %zu has %lu restart markers; its %lu MCUs at a restart interval "
                  "of %u need %lu)",
                  st.scan_at, st.restarts_seen, st.scan_mcus, st.restart_interval, needed);
}

// At the end-of-image marker: stb hands out its planes uninitialised where no scan wrote them.
std::string image_fault(const JpegState& st) {
    if (!st.frame) return "";  // stb refuses a file without a frame
    if (!st.scanned) return "corrupt JPEG (a frame but no scan before the end-of-image marker)";
    for (unsigned c = 0; c < st.components; ++c)
        if (!st.decoded[c]) return strfmt("corrupt JPEG (no scan decodes the frame's component %u)", st.id[c]);
    return "";
}

uint32_t be32(const uint8_t* p) { return uint32_t(p[0]) << 24 | uint32_t(p[1]) << 16 | uint32_t(p[2]) << 8 | p[3]; }

// What IHDR says about the size of the inflated pixel data.
struct PngHeader {
    uint32_t width = 0, height = 0;
    unsigned channels = 0, depth = 0;  // 0: no usable IHDR (stb then refuses the file)
    bool interlaced = false;
};

PngHeader read_png_header(const uint8_t* b) {
    PngHeader h;
    h.width = be32(b);
    h.height = be32(b + 4);
    const unsigned depth = b[8], color = b[9];
    const unsigned channels = color == 0 ? 1 : color == 2 ? 3 : color == 3 ? 1 : color == 4 ? 2 : color == 6 ? 4 : 0;
    if (channels && (depth == 1 || depth == 2 || depth == 4 || depth == 8 || depth == 16)) {
        h.channels = channels;
        h.depth = depth;
    }
    h.interlaced = b[12] == 1;
    return h;
}

// Bytes of filtered scanlines (a filter byte, then the packed pixels) the image needs: one
// pass, or Adam7's seven.
uint64_t png_raw_size(const PngHeader& h) {
    auto pass = [&](uint64_t w, uint64_t rows) { return w && rows ? ((w * h.channels * h.depth + 7) / 8 + 1) * rows : 0; };
    if (!h.interlaced) return pass(h.width, h.height);
    static const unsigned x0[7] = {0, 4, 0, 2, 0, 1, 0}, y0[7] = {0, 0, 4, 0, 2, 0, 1};
    static const unsigned dx[7] = {8, 8, 4, 4, 2, 2, 1}, dy[7] = {8, 8, 8, 4, 4, 2, 2};
    uint64_t total = 0;
    for (int p = 0; p < 7; ++p) {
        const uint64_t w = h.width > x0[p] ? (h.width - x0[p] + dx[p] - 1) / dx[p] : 0;
        const uint64_t rows = h.height > y0[p] ? (h.height - y0[p] + dy[p] - 1) / dy[p] : 0;
        total += pass(w, rows);
    }
    return total;
}

// The inflated data may run somewhat longer than the image needs (stb accepts trailing bytes,
// which some encoders write), not without bound. Apple's CgBI files carry deflate without the
// zlib header.
std::string pixel_data_fault(const PngHeader& h, bool cgbi, const std::vector<uint8_t>& data) {
    const size_t header_bytes = cgbi ? 0 : 2;
    if (h.channels == 0 || data.size() < header_bytes) return "";  // stb says what is wrong
    return deflate_fault(data.data(), data.size(), header_bytes, 2 * png_raw_size(h) + 65536);
}

} // namespace

bool is_png(const uint8_t* d, size_t n) {
    static const uint8_t sig[8] = {0x89, 'P', 'N', 'G', '\r', '\n', 0x1a, '\n'};
    return n >= 8 && std::memcmp(d, sig, 8) == 0;
}

// Segments are skipped by their length fields; between them (entropy-coded data) a 0xFF is
// followed by 0x00 or a restart marker, so any other FF xx starts the next segment.
std::string jpeg_fault(const uint8_t* d, size_t n) {
    // stb takes fill bytes before the start-of-image marker too.
    if (n < 2) return "";
    size_t pos = 1;
    while (pos < n && d[0] == 0xFF && d[pos] == 0xFF) ++pos;
    if (d[0] != 0xFF || pos >= n || d[pos] != 0xD8) return "";
    const Bytes b{d, n};
    JpegState st;
    for (++pos; pos + 1 < n;) {
        const unsigned m = d[pos + 1];
        if (d[pos] != 0xFF || m == 0xFF) {  // scan data, or a fill byte before a marker
            ++pos;
            continue;
        }
        const bool restart = m >= 0xD0 && m <= 0xD7;
        if (m == 0x00 || m == 0x01 || restart || m == 0xD8) {  // stuffed zero, TEM, RSTn, SOI
            if (restart && st.in_scan) ++st.restarts_seen;
            pos += 2;
            continue;
        }
        std::string fault = restart_fault(st);
        if (!fault.empty()) return fault;
        if (m == 0xD9) return image_fault(st);  // stb reads no further
        const unsigned len = b.be16(pos + 2);
        if (len < 2) return strfmt("corrupt JPEG (the segment at offset %zu has the length %u)", pos, len);
        if (m == 0xC4) {
            fault = huffman_fault(b, pos, st);
        } else if (m == 0xDB) {
            note_quant_tables(b, pos, st);
        } else if (m == 0xC0 || m == 0xC1 || m == 0xC2) {
            note_frame(b, pos, m == 0xC2, st);
        } else if (m == 0xDD) {
            st.restart_interval = b.be16(pos + 4);  // stb refuses a DRI of another length than 4
        } else if (m == 0xDA) {
            fault = scan_fault(b, pos, st);
            st.scanned = true;
        }
        if (!fault.empty()) return fault;
        pos += 2 + size_t(len);
    }
    // A file without any scan is left to stb, which says what it lacks.
    return st.scanned ? "truncated JPEG (no end-of-image marker after the last scan)" : "";
}

std::string png_fault(const uint8_t* d, size_t n) {
    if (!is_png(d, n)) return "";
    PngHeader header;
    bool cgbi = false;                // stb takes a CgBI chunk anywhere before IEND
    std::vector<uint8_t> pixel_data;  // the IDAT chunks' data, one zlib stream
    size_t pos = 8;
    while (pos < n) {
        if (n - pos < 8) return strfmt("truncated PNG: %zu stray bytes at offset %zu", n - pos, pos);
        const uint32_t len = be32(d + pos);
        const size_t left = n - pos - 8;  // after the length and type fields; data and CRC follow
        if (uint64_t(len) + 4 > left)
            return strfmt("truncated PNG: the chunk at offset %zu claims %u bytes and a CRC, %zu remain", pos, len, left);
        const uint8_t* type = d + pos + 4;
        const uint8_t* body = d + pos + 8;
        if (std::memcmp(type, "IHDR", 4) == 0 && len == 13) header = read_png_header(body);
        if (std::memcmp(type, "CgBI", 4) == 0) cgbi = true;
        if (std::memcmp(type, "IDAT", 4) == 0) pixel_data.insert(pixel_data.end(), body, body + len);
        pos += 12 + size_t(len);
        if (std::memcmp(type, "IEND", 4) == 0) return pixel_data_fault(header, cgbi, pixel_data);
    }
    return "truncated PNG: no IEND chunk";
}

} // namespace dd
