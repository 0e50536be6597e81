// The DEFLATE walk that checks PNG pixel data before stb_image inflates it
// (pipeline/deflate_check.h): streams zlib wrote pass; streams built bit by bit with one defect
// each get their exact message.
#include <doctest/doctest.h>

#include <string>
#include <vector>

#include "pipeline/deflate_check.h"

using namespace dd;

namespace {

// A DEFLATE stream written bit by bit: header fields and extra bits least significant bit
// first, Huffman codes most significant bit first (RFC 1951 §3.1.1).
struct Stream {
    std::vector<uint8_t> bytes;
    unsigned bit = 8;  // bits used in the last byte
    Stream& put(unsigned b) {
        if (bit == 8) bytes.push_back(0), bit = 0;
        bytes.back() |= uint8_t(b << bit++);
        return *this;
    }
    Stream& bits(uint32_t v, unsigned n) {
        for (unsigned i = 0; i < n; ++i) put(v >> i & 1);
        return *this;
    }
    Stream& code(uint32_t c, unsigned n) {
        for (unsigned i = n; i-- > 0;) put(c >> i & 1);
        return *this;
    }
    // A literal/length symbol of the fixed code (§3.2.6).
    Stream& fixed(unsigned sym) {
        if (sym < 144) return code(0x30 + sym, 8);
        if (sym < 256) return code(0x190 + sym - 144, 9);
        if (sym < 280) return code(sym - 256, 7);
        return code(0xC0 + sym - 280, 8);
    }
    Stream& byte_align() {
        bit = 8;
        return *this;
    }
    Stream& byte(uint8_t b) {
        bytes.push_back(b);
        return *this;
    }
    std::string fault(uint64_t max_output = 1 << 20) const { return deflate_fault(bytes.data(), bytes.size(), 0, max_output); }
};

Stream fixed_block() { return Stream().bits(1, 1).bits(1, 2); }  // final, fixed code

// The header of a final dynamic block whose literal/length code gives symbol s the length
// lit_lengths[s] (257 sent) and whose distance code is one 1-bit code. The lengths go out with
// a code-length code of four bits for each of 0..15 (canonical: length v is sent as v).
Stream dynamic_block(const std::vector<uint8_t>& lit_lengths) {
    Stream s;
    s.bits(1, 1).bits(2, 2).bits(0, 5).bits(0, 5).bits(15, 4);
    for (int i = 0; i < 19; ++i) s.bits(i < 3 ? 0 : 4, 3);  // the order starts 16, 17, 18
    for (size_t i = 0; i < 257; ++i) s.code(i < lit_lengths.size() ? lit_lengths[i] : 0, 4);
    return s.code(1, 4);
}

// Literals 0..13 of lengths 1..14 (symbol l - 1: l - 1 ones, then a zero) and end-of-block of
// 15 bits; `with_14` adds literal 14 of 15 bits, which completes the code.
std::vector<uint8_t> long_code_lengths(bool with_14) {
    std::vector<uint8_t> lengths(257, 0);
    for (int l = 1; l <= 14; ++l) lengths[size_t(l - 1)] = uint8_t(l);
    if (with_14) lengths[14] = 15;
    lengths[256] = 15;
    return lengths;
}

// zlib 1.2.13, level 9, raw deflate: one dynamic-code block of 234 bytes of text.
const std::vector<uint8_t> kZlibDynamic = {
    0xcd, 0x8c, 0xbb, 0x0d, 0x80, 0x30, 0x0c, 0x05, 0x57, 0x79, 0x0b, 0xc0, 0x00, 0x74, 0x48, 0x2e,
    0xa9, 0xd8, 0xc0, 0x4a, 0x0c, 0xb8, 0x88, 0x13, 0x39, 0x1f, 0xd6, 0x27, 0x63, 0x50, 0xde, 0x49,
    0x77, 0xe4, 0x3a, 0xd4, 0x6e, 0x92, 0xd2, 0x9e, 0x0d, 0x51, 0xac, 0x0a, 0x92, 0x34, 0xd7, 0x30,
    0x61, 0x3a, 0x5c, 0x9e, 0x13, 0x6a, 0x77, 0xcf, 0xdd, 0xe2, 0x32, 0x54, 0x5e, 0x04, 0x4e, 0xe2,
    0x5c, 0xc1, 0x16, 0x51, 0x0b, 0xfb, 0x4c, 0x0e, 0xa5, 0xfd, 0x5c, 0x41, 0x3f, 0xbe, 0x7d};

std::string too_big(uint64_t max) {
    return "corrupt PNG: the compressed pixel data inflates to more than " + std::to_string(max) +
           " bytes, more than the image's size allows";
}

} // namespace

TEST_CASE("deflate_fault: stored, fixed and dynamic blocks pass, within the output limit") {
    CHECK(deflate_fault(kZlibDynamic.data(), kZlibDynamic.size(), 0, 234) == "");
    CHECK(deflate_fault(kZlibDynamic.data(), kZlibDynamic.size(), 0, 233) == too_big(233));

    // Not final, stored, 3 bytes; then final, fixed: "ab", a match of 3 at distance 2, end.
    Stream s;
    s.bits(0, 1).bits(0, 2).byte_align().byte(3).byte(0).byte(0xFC).byte(0xFF).byte('x').byte('y').byte('z');
    s.bits(1, 1).bits(1, 2).fixed('a').fixed('b').fixed(257).code(1, 5).fixed(256);
    CHECK(s.fault(8) == "");
    CHECK(s.fault(7) == too_big(7));
    CHECK(s.fault(2) == too_big(2));  // already in the stored block
}

TEST_CASE("deflate_fault: codes longer than the lookup table") {
    // Complete code: literal 14 is 14 ones and a zero, end-of-block 15 ones; literal 10 (11
    // bits) is 10 ones and a zero. Three literals, then the end.
    Stream s = dynamic_block(long_code_lengths(true));
    s.code((1u << 15) - 2, 15).code((1u << 11) - 2, 11).code(0, 1).code((1u << 15) - 1, 15);
    CHECK(s.fault(3) == "");
    CHECK(s.fault(2) == too_big(2));
    // Without literal 14, end-of-block takes 14 ones and a zero, and 15 ones start no code
    // (they start after 17 + 19 x 3 + 258 x 4 header bits and literal 0: bit 1107, byte 138).
    Stream gap = dynamic_block(long_code_lengths(false));
    gap.code(0, 1).code((1u << 15) - 1, 15);
    CHECK(gap.fault() == "corrupt PNG: an undefined literal/length code at byte 138 of the compressed pixel data");
}

TEST_CASE("deflate_fault: codes deflate does not define") {
    // stb 2.27 takes distance codes 30 and 31 as distance 0: it would copy bytes it never wrote.
    CHECK(fixed_block().fixed('a').fixed(257).code(30, 5).fixed(256).fault() ==
          "corrupt PNG: distance code 30, which deflate does not define, at byte 2 of the compressed pixel data");
    CHECK(fixed_block().fixed('a').fixed(257).code(31, 5).fixed(256).fault() ==
          "corrupt PNG: distance code 31, which deflate does not define, at byte 2 of the compressed pixel data");
    CHECK(fixed_block().fixed('a').fixed(286).fault() ==
          "corrupt PNG: length code 286, which deflate does not define, at byte 2 of the compressed pixel data");
    // A match may reach back only over what is decoded.
    CHECK(fixed_block().fixed('a').fixed(257).code(1, 5).fixed(256).fault() ==
          "corrupt PNG: a match reaches 2 bytes back, only 1 are decoded, at byte 2 of the compressed pixel data");
    CHECK(Stream().bits(1, 1).bits(3, 2).fault() ==
          "corrupt PNG: a block of the reserved type 3 at byte 0 of the compressed pixel data");
    // After a 2-byte zlib header: offsets count from the header.
    Stream zlib;
    zlib.byte(0x78).byte(0xDA).bits(1, 1).bits(1, 2).fixed('a').fixed(257).code(30, 5).fixed(256);
    CHECK(deflate_fault(zlib.bytes.data(), zlib.bytes.size(), 2, 1 << 20) ==
          "corrupt PNG: distance code 30, which deflate does not define, at byte 4 of the compressed pixel data");
}

TEST_CASE("deflate_fault: cut-off streams") {
    // "a" and no end-of-block code: the zero bits past the end would read as one.
    CHECK(fixed_block().fixed('a').fault() == "truncated PNG: the compressed pixel data ends inside a block");
    // A block that is not the last, then nothing.
    CHECK(Stream().bits(0, 1).bits(1, 2).fixed('a').fixed(256).byte_align().fault() ==
          "truncated PNG: the compressed pixel data ends inside a block header");
    Stream stored;
    stored.bits(1, 1).bits(0, 2).byte_align().byte(5).byte(0).byte(0xFA).byte(0xFF).byte('x');
    CHECK(stored.fault() == "truncated PNG: the compressed pixel data ends inside a block");
    Stream mismatch;
    mismatch.bits(1, 1).bits(0, 2).byte_align().byte(3).byte(0).byte(3).byte(0).byte('x').byte('y').byte('z');
    CHECK(mismatch.fault() == "corrupt PNG: a stored block's length check fails at byte 5 of the compressed pixel data");
}

TEST_CASE("deflate_fault: dynamic block headers") {
    // HLIT, HDIST, HCLEN: 257 + 30 literal/length codes claimed.
    CHECK(Stream().bits(1, 1).bits(2, 2).bits(30, 5).bits(0, 5).bits(0, 4).fault() ==
          "corrupt PNG: a block header claims 287 literal/length and 1 distance codes; deflate has 286 and 30");
    // All 19 code-length codes 1 bit long: more codes than 1-bit strings (found after 17 + 19 x 3 bits).
    Stream over;
    over.bits(1, 1).bits(2, 2).bits(0, 5).bits(0, 5).bits(15, 4);
    for (int i = 0; i < 19; ++i) over.bits(1, 3);
    CHECK(over.fault() == "corrupt PNG: a block's code-length code is over-subscribed at byte 9 of the compressed pixel data");
    // Code-length codes for 16, 17, 18, 0 (the first four in the order they are sent): only
    // symbol 0 has one (bit 0), so bit 1 starts no code.
    Stream undefined;
    undefined.bits(1, 1).bits(2, 2).bits(0, 5).bits(0, 5).bits(0, 4).bits(0, 3).bits(0, 3).bits(0, 3).bits(1, 3);
    undefined.code(1, 1);
    CHECK(undefined.fault() == "corrupt PNG: an undefined code-length code at byte 3 of the compressed pixel data");
    // 16 (repeat the previous length) and 0 with 1-bit codes: 0 is code 0, 16 code 1.
    Stream repeat;
    repeat.bits(1, 1).bits(2, 2).bits(0, 5).bits(0, 5).bits(0, 4).bits(1, 3).bits(0, 3).bits(0, 3).bits(1, 3);
    repeat.code(1, 1).bits(0, 2);
    CHECK(repeat.fault() == "corrupt PNG: a block's code lengths repeat one before the first at byte 3 of the compressed pixel data");
    // Every length 0: no end-of-block code.
    Stream no_end;
    no_end.bits(1, 1).bits(2, 2).bits(0, 5).bits(0, 5).bits(0, 4).bits(1, 3).bits(0, 3).bits(0, 3).bits(1, 3);
    for (int i = 0; i < 258; ++i) no_end.code(0, 1);
    CHECK(no_end.fault() == "corrupt PNG: a block without an end-of-block code at byte 35 of the compressed pixel data");
}
