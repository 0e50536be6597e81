// The JPEG and PNG checks that run before stb_image (pipeline/image_prescan.h): hand-built
// JPEGs with one defect each get their exact message; real baseline, progressive and restart-
// marker JPEGs pass and decode; a PNG the fuzzer found and two decompression bombs are refused.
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

TEST_CASE("jpeg_fault: a restart interval needs its restart markers") {
    // 16 x 16, one component: a one-component scan codes 2 x 2 blocks, so at an interval of 1
    // a marker must follow blocks 1, 2 and 3 (not the last).
    const std::vector<uint8_t> interval_1 = {0x00, 0x01};
    JpegBytes none = with_tables(0xC0, {0x11});
    none.segment(0xDD, interval_1);
    const size_t at = none.offset();
    none.segment(0xDA, scan({0x00}, 0, 63, 0)).raw({0x12, 0xFF, 0xD0, 0x34}).end();
    CHECK(none.fault() == "corrupt JPEG (the scan at offset " + std::to_string(at) +
                              " has 1 restart markers; its 4 MCUs at a restart interval of 1 need 3)");
    JpegBytes all = with_tables(0xC0, {0x11});
    all.segment(0xDD, interval_1).segment(0xDA, scan({0x00}, 0, 63, 0));
    all.raw({0x12, 0xFF, 0xD0, 0x34, 0xFF, 0xD1, 0x56, 0xFF, 0xD2, 0x78}).end();
    CHECK(all.fault() == "");
    // Interleaved 4:2:0 (Y 2 x 2, Cb 1 x 1): one MCU of 16 x 16, nothing to restart. Its Cb
    // alone is one 8 x 8 block, Y alone four: the count follows the scan, not the frame.
    JpegBytes mcu = with_tables(0xC0, {0x22, 0x11});
    mcu.segment(0xDD, interval_1).segment(0xDA, scan({0x00, 0x00}, 0, 63, 0)).raw({0x12}).end();
    CHECK(mcu.fault() == "");
    JpegBytes chroma = with_tables(0xC2, {0x22, 0x11});
    chroma.segment(0xDD, interval_1).segment(0xDA, {1, 2, 0x00, 0, 0, 0}).raw({0x12});  // first DC pass of Cb
    const size_t luma_at = chroma.offset();
    chroma.segment(0xDA, {1, 1, 0x00, 0, 0, 0}).raw({0x12}).end();  // first DC pass of Y
    CHECK(chroma.fault() == "corrupt JPEG (the scan at offset " + std::to_string(luma_at) +
                                " has 0 restart markers; its 4 MCUs at a restart interval of 1 need 3)");
    // An interval of 0 turns restarts off; a DRI after a scan counts only for the scans after it.
    JpegBytes off = with_tables(0xC0, {0x11});
    off.segment(0xDD, interval_1).segment(0xDD, {0x00, 0x00}).segment(0xDA, scan({0x00}, 0, 63, 0)).raw({0x12});
    off.segment(0xDD, {0x00, 0x04}).end();
    CHECK(off.fault() == "");

    // Pillow (libjpeg-turbo), 40 x 24: a marker after every MCU of a baseline 4:2:0 file (6 MCUs,
    // 5 markers), every 2 MCUs of a progressive one (its single-component scans count blocks).
    for (const char* name : {"restart_420.jpg", "restart_progressive.jpg"}) {
        CAPTURE(name);
        const Image8 im = load_image_rgb8(ddtest::data_dir() + "/images/" + name);
        CHECK(im.width == 40);
        CHECK(im.height == 24);
    }
    // The baseline file with its markers cut out: stb 2.27 would stop after the first MCU and
    // return the rest of the image undecoded.
    const std::string cut = ddtest::data_dir() + "/images/restart_missing.jpg";
    CHECK_THROWS_WITH(load_image_rgb8(cut),
                      (cut + ": corrupt JPEG (the scan at offset 615 has 0 restart markers; its 6 MCUs at a restart "
                             "interval of 1 need 5)")
                          .c_str());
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

TEST_CASE("png_fault: the pixel data is inflated in the walk first") {
    const std::string dir = ddtest::data_dir() + "/images/";
    // The fuzzer's find: a 2 x 2 grey PNG whose deflate stream uses distance code 31; stb 2.27
    // copied 0 bytes back, i.e. bytes it had not written, into the image.
    const std::string d31 = dir + "png_distance_31.png";
    CHECK_THROWS_WITH(load_image_rgb8(d31), (d31 + ": not a readable JPEG or PNG image (corrupt PNG: distance code 31, "
                                                 "which deflate does not define, at byte 7 of the compressed pixel data)")
                                                    .c_str());
    // 1 MiB of zeros in 1 KB for a 1 x 1 grey image (2 bytes of scanline: filter byte and
    // pixel), and for an interlaced 5 x 9 RGB one (Adam7: 8 + 8 + 7 + 12 + 20 + 35 + 64 = 154
    // bytes). The limit is twice that plus 64 KiB; stb would inflate the whole MiB first.
    const std::string bomb = dir + "png_bomb.png";
    CHECK_THROWS_WITH(load_png_gray16(bomb), (bomb + ": not a readable PNG image (corrupt PNG: the compressed pixel data "
                                                     "inflates to more than 65540 bytes, more than the image's size allows)")
                                                        .c_str());
    // Apple's CgBI PNGs carry deflate without the zlib header, and stb reads them so.
    const Image8 cgbi = load_image_rgb8(dir + "cgbi_valid.png");
    CHECK(cgbi.width == 2);
    CHECK(cgbi.height == 2);
    const std::string cgbi_d30 = dir + "cgbi_distance_30.png";
    CHECK_THROWS_WITH(load_image_rgb8(cgbi_d30), (cgbi_d30 + ": not a readable JPEG or PNG image (corrupt PNG: distance "
                                                               "code 30, which deflate does not define, at byte 3 of the "
                                                               "compressed pixel data)")
                                                                  .c_str());
    const std::string adam7 = dir + "png_bomb_interlaced.png";
    CHECK_THROWS_WITH(load_image_rgb8(adam7),
                      (adam7 + ": not a readable JPEG or PNG image (corrupt PNG: the compressed pixel data inflates to "
                               "more than 65844 bytes, more than the image's size allows)")
                          .c_str());
}
