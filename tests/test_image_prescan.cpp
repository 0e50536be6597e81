// The JPEG checks that run before stb_image (pipeline/image_prescan.h): hand-built files with
// one defect each get their exact message; real baseline and progressive JPEGs pass and decode.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "pipeline/image_io.h"
#include "pipeline/image_prescan.h"
#include "test_util.h"

using namespace dd;

namespace {

// A JPEG put together segment by segment; `offset()` is where the next segment will start.
struct JpegBytes {
    std::vector<uint8_t> bytes;
    JpegBytes() { raw({0xFF, 0xD8}); }
    size_t offset() const { return bytes.size(); }
    JpegBytes& segment(uint8_t marker, const std::vector<uint8_t>& body) {
        const size_t len = body.size() + 2;
        bytes.insert(bytes.end(), {0xFF, marker, uint8_t(len >> 8), uint8_t(len & 0xFF)});
        bytes.insert(bytes.end(), body.begin(), body.end());
        return *this;
    }
    JpegBytes& raw(const std::vector<uint8_t>& b) {
        bytes.insert(bytes.end(), b.begin(), b.end());
        return *this;
    }
    JpegBytes& end() { return raw({0xFF, 0xD9}); }
    std::string fault() const { return jpeg_fault(bytes.data(), bytes.size()); }
};

// One Huffman table: class/id byte, 16 code counts, the symbols.
std::vector<uint8_t> table(uint8_t class_id, const std::vector<uint8_t>& counts, const std::vector<uint8_t>& symbols) {
    std::vector<uint8_t> t = {class_id};
    for (size_t i = 0; i < 16; ++i) t.push_back(i < counts.size() ? counts[i] : 0);
    t.insert(t.end(), symbols.begin(), symbols.end());
    return t;
}

// A 16 x 16 frame of components (id, H << 4 | V, quant table 0).
std::vector<uint8_t> frame(const std::vector<uint8_t>& sampling) {
    std::vector<uint8_t> f = {8, 0, 16, 0, 16, uint8_t(sampling.size())};
    for (size_t c = 0; c < sampling.size(); ++c) f.insert(f.end(), {uint8_t(c + 1), sampling[c], 0});
    return f;
}

// A scan of components 1.. with (DC << 4 | AC) tables each, spectral range ss..se, Ah << 4 | Al.
std::vector<uint8_t> scan(const std::vector<uint8_t>& tables, uint8_t ss, uint8_t se, uint8_t ah_al) {
    std::vector<uint8_t> s = {uint8_t(tables.size())};
    for (size_t c = 0; c < tables.size(); ++c) s.insert(s.end(), {uint8_t(c + 1), tables[c]});
    s.insert(s.end(), {ss, se, ah_al});
    return s;
}

const std::vector<uint8_t> kDc0 = table(0x00, {1}, {0}), kAc0 = table(0x10, {1}, {0});

// Quantisation table `id` (8-bit entries, all 1).
std::vector<uint8_t> quant(uint8_t id) {
    std::vector<uint8_t> q(65, 1);
    q[0] = id;
    return q;
}

// SOI, tables DC 0, AC 0 and quantisation 0, then a frame of `sampling` (start of frame `sof`).
JpegBytes with_tables(uint8_t sof, const std::vector<uint8_t>& sampling) {
    JpegBytes j;
    j.segment(0xC4, kDc0).segment(0xC4, kAc0).segment(0xDB, quant(0)).segment(sof, frame(sampling));
    return j;
}

} // namespace

TEST_CASE("jpeg_fault: a Huffman table with more than 256 codes") {
    std::vector<uint8_t> counts(16, 0);
    counts[14] = 100, counts[15] = 200;
    JpegBytes j;
    j.segment(0xC4, table(0x02, counts, std::vector<uint8_t>(300, 0))).end();
    CHECK(j.fault() == "corrupt JPEG (the Huffman table at offset 6 defines 300 codes; a table holds at most 256)");
    // stb also reads a file whose start-of-image marker has fill bytes before it.
    j.bytes.insert(j.bytes.begin(), 3, 0xFF);
    CHECK(j.fault() == "corrupt JPEG (the Huffman table at offset 9 defines 300 codes; a table holds at most 256)");

    // What the fuzzer found (fill byte before the DHT marker, 1288 codes claimed): stb 2.27
    // wrote past its 257-entry size list. Refused with the file's name, before stb sees it.
    const std::string path = ddtest::data_dir() + "/images/huffman_overflow.jpg";
    CHECK_THROWS_WITH(load_image_rgb8(path),
                      (path + ": corrupt JPEG (the Huffman table at offset 7 defines 1288 codes; a table holds at most 256)").c_str());
    // Its next find: 73 fill bytes before the start-of-image marker, then a 404-code AC table.
    const std::string filled = ddtest::data_dir() + "/images/fill_before_soi.jpg";
    CHECK_THROWS_WITH(load_image_rgb8(filled),
                      (filled + ": corrupt JPEG (the Huffman table at offset 287 defines 404 codes; a table holds at most 256)").c_str());
}

TEST_CASE("jpeg_fault: a scan that uses an undefined Huffman table") {
    JpegBytes j = with_tables(0xC0, {0x11, 0x11});
    const size_t at = j.offset();
    j.segment(0xDA, scan({0x00, 0x01}, 0, 63, 0)).end();
    CHECK(j.fault() == "corrupt JPEG (the scan at offset " + std::to_string(at) +
                           " uses AC Huffman table 1, which no DHT segment before it defines)");

    // A table defined only after the scan does not count.
    JpegBytes late;
    late.segment(0xC4, kAc0).segment(0xDB, quant(0)).segment(0xC0, frame({0x11}));
    const size_t late_at = late.offset();
    late.segment(0xDA, scan({0x00}, 0, 63, 0)).segment(0xC4, kDc0).end();
    CHECK(late.fault() == "corrupt JPEG (the scan at offset " + std::to_string(late_at) +
                              " uses DC Huffman table 0, which no DHT segment before it defines)");
}

TEST_CASE("jpeg_fault: a scan whose component has no quantisation table") {
    JpegBytes j;
    j.segment(0xC4, kDc0).segment(0xC4, kAc0).segment(0xC0, frame({0x11}));
    const size_t at = j.offset();
    j.segment(0xDA, scan({0x00}, 0, 63, 0)).end();
    CHECK(j.fault() == "corrupt JPEG (the scan at offset " + std::to_string(at) +
                           " uses quantisation table 0, which no DQT segment before it defines)");
    // Two tables in one DQT segment, the second 16-bit: both count.
    std::vector<uint8_t> two = quant(0x01);
    two.push_back(0x10);
    two.insert(two.end(), 128, 1);
    JpegBytes ok;
    ok.segment(0xC4, kDc0).segment(0xC4, kAc0).segment(0xDB, two).segment(0xC0, {8, 0, 16, 0, 16, 2, 1, 0x11, 1, 2, 0x11, 0});
    ok.segment(0xDA, scan({0x00, 0x00}, 0, 63, 0)).raw({0x12}).end();
    CHECK(ok.fault() == "");
}

TEST_CASE("jpeg_fault: the image must be decoded whole by the end-of-image marker") {
    JpegBytes none = with_tables(0xC0, {0x11});
    none.end();
    CHECK(none.fault() == "corrupt JPEG (a frame but no scan before the end-of-image marker)");
    // Component 2 of 2 in no scan.
    JpegBytes part = with_tables(0xC0, {0x11, 0x11});
    part.segment(0xDA, scan({0x00}, 0, 63, 0)).raw({0x12}).end();
    CHECK(part.fault() == "corrupt JPEG (no scan decodes the frame's component 2)");
    // Progressive: an AC scan alone does not decode a component; its first DC pass does.
    JpegBytes ac_only = with_tables(0xC2, {0x11});
    ac_only.segment(0xDA, scan({0x00}, 1, 63, 0)).raw({0x12}).end();
    CHECK(ac_only.fault() == "corrupt JPEG (no scan decodes the frame's component 1)");
    // No frame at all: stb says what it lacks.
    JpegBytes bare;
    bare.end();
    CHECK(bare.fault() == "");
}

TEST_CASE("jpeg_fault: progressive scans need only the Huffman tables they decode with") {
    // First DC pass: the DC table only; DC refinement (Ah 1): none; first AC pass: AC only.
    JpegBytes j;
    j.segment(0xC4, table(0x02, {1}, {0})).segment(0xDB, quant(0)).segment(0xC2, frame({0x11}));
    j.segment(0xDA, scan({0x23}, 0, 0, 0x01)).raw({0x12, 0xFF, 0x00, 0x34});
    j.segment(0xDA, scan({0x33}, 0, 0, 0x10)).raw({0x56});
    j.segment(0xC4, table(0x13, {1}, {0})).segment(0xDA, scan({0x03}, 1, 63, 0)).raw({0x78});
    CHECK(j.fault() == "truncated JPEG (no end-of-image marker after the last scan)");
    j.end();
    CHECK(j.fault() == "");
    JpegBytes dc;
    dc.segment(0xDB, quant(0)).segment(0xC2, frame({0x11}));
    const size_t at = dc.offset();
    dc.segment(0xDA, scan({0x00}, 0, 0, 0)).end();
    CHECK(dc.fault() == "corrupt JPEG (the scan at offset " + std::to_string(at) +
                            " uses DC Huffman table 0, which no DHT segment before it defines)");
}

TEST_CASE("jpeg_fault: segment walk") {
    JpegBytes short_len;
    short_len.raw({0xFF, 0xE0, 0x00, 0x01}).end();
    CHECK(short_len.fault() == "corrupt JPEG (the segment at offset 2 has the length 1)");
    // Segments are skipped by length: a scan header inside an APP1 payload (a thumbnail) is not a
    // scan, so no end-of-image marker is required after it.
    JpegBytes app;
    app.segment(0xE1, {0xFF, 0xDA, 0x00, 0x02, 0x00});
    CHECK(app.fault() == "");
    // Restart markers and stuffed zeros inside scan data are not segments.
    JpegBytes rst = with_tables(0xC0, {0x11});
    rst.segment(0xDA, scan({0x00}, 0, 63, 0)).raw({0x01, 0xFF, 0x00, 0xFF, 0xD0, 0xFF, 0xFF, 0xD1, 0x02}).end();
    CHECK(rst.fault() == "");
    const uint8_t not_jpeg[] = {0x89, 'P', 'N', 'G'};
    CHECK(jpeg_fault(not_jpeg, sizeof not_jpeg) == "");
}

TEST_CASE("load_image_rgb8: baseline and progressive JPEGs from another encoder pass the checks") {
    // Pillow 13 (libjpeg-turbo): 24 x 16 baseline 4:2:2, progressive 4:2:0 (with DC and AC refinement
    // scans) and progressive greyscale (tests/data/images/README.md).
    for (const char* name : {"baseline_422.jpg", "progressive_420.jpg", "progressive_grey.jpg"}) {
        CAPTURE(name);
        const std::string path = ddtest::data_dir() + "/images/" + name;
        const std::vector<uint8_t> bytes = ddtest::read_bytes(path);
        CHECK(jpeg_fault(bytes.data(), bytes.size()) == "");
        const Image8 im = load_image_rgb8(path);
        CHECK(im.width == 24);
        CHECK(im.height == 16);
    }
}
