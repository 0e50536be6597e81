#include "pipeline/deflate_check.h"

#include <algorithm>
#include <cstring>

#include "tensor/error.h"

namespace dd {

namespace {

// Bits in stream order (least significant bit of each byte first); zeros past the end, with
// the position kept so that running past the end is seen.
struct Bits {
    const uint8_t* d;
    size_t n;
    uint64_t pos = 0;  // in bits
    uint32_t peek(unsigned count) const {  // count <= 24
        const size_t byte = size_t(pos >> 3);
        uint32_t v = 0;
        if (byte + 4 <= n) {
            std::memcpy(&v, d + byte, 4);  // little-endian hosts only (as is all of ddcore)
        } else {
            for (size_t i = 0; i < 4; ++i) v |= uint32_t(byte + i < n ? d[byte + i] : 0) << (8 * i);
        }
        return (v >> (pos & 7)) & ((1u << count) - 1);
    }
    uint32_t take(unsigned count) {
        const uint32_t v = peek(count);
        pos += count;
        return v;
    }
    bool past_end() const { return pos > uint64_t(n) * 8; }
};

// A canonical Huffman code. Codes of up to kFastBits bits are looked up in one table indexed
// by the next kFastBits stream bits (entry = symbol | code length << 9; kLonger where a longer
// code starts with those bits, 0 where no code does); longer codes are decoded bit by bit from
// the count of codes of each length. The table stays small because a dynamic block of a few
// bytes can declare 15-bit codes: a full 2^15 table per block would cost far more than stb's
// own decoding of such a stream.
constexpr unsigned kFastBits = 10;
constexpr uint16_t kLonger = 0xFFFF;

struct Code {
    uint16_t fast[1u << kFastBits] = {};
    uint16_t count[16] = {};     // codes of each length
    uint16_t sorted[288] = {};   // the symbols in code order (by length, then by symbol)
};

// Builds the code of `lengths` (0: symbol unused). Over-subscribed lengths are refused (zlib
// refuses them too); an incomplete code is kept, and a stream that reaches one of its missing
// codes is refused when it does.
bool build_code(const uint8_t* lengths, unsigned symbols, Code& code) {
    std::fill(code.count, code.count + 16, 0);
    for (unsigned s = 0; s < symbols; ++s) ++code.count[lengths[s]];
    code.count[0] = 0;
    long left = 1;
    for (unsigned len = 1; len < 16; ++len) {
        left = 2 * left - long(code.count[len]);
        if (left < 0) return false;
    }
    unsigned offset[16] = {}, next[16] = {};
    for (unsigned len = 1, c = 0; len < 16; ++len) {
        offset[len] = offset[len - 1] + code.count[len - 1];
        c = (c + code.count[len - 1]) << 1;
        next[len] = c;
    }
    std::fill(code.fast, code.fast + (1u << kFastBits), 0);
    for (unsigned s = 0; s < symbols; ++s) {
        const unsigned len = lengths[s];
        if (len == 0) continue;
        code.sorted[offset[len]++] = uint16_t(s);
        const unsigned c = next[len]++;
        unsigned reversed = 0;  // codes are sent most significant bit first
        for (unsigned i = 0; i < len; ++i) reversed |= ((c >> i) & 1u) << (len - 1 - i);
        if (len <= kFastBits) {
            for (unsigned at = reversed; at < (1u << kFastBits); at += 1u << len) code.fast[at] = uint16_t(s | len << 9);
        } else {
            code.fast[reversed & ((1u << kFastBits) - 1)] = kLonger;
        }
    }
    return true;
}

// The next symbol, or -1 where the bits start no code.
int decode(Bits& in, const Code& code) {
    const uint32_t ahead = in.peek(15);
    const uint16_t e = code.fast[ahead & ((1u << kFastBits) - 1)];
    if (e == 0) return -1;
    if (e != kLonger) {
        in.pos += e >> 9;
        return e & 511;
    }
    // Canonical decoding: codes of length len are the count[len] values from first on.
    unsigned c = 0, first = 0, index = 0;
    for (unsigned len = 1; len < 16; ++len) {
        c |= (ahead >> (len - 1)) & 1u;
        if (c - first < code.count[len]) {
            in.pos += len;
            return code.sorted[index + c - first];
        }
        index += code.count[len];
        first = (first + code.count[len]) << 1;
        c <<= 1;
    }
    return -1;
}

// RFC 1951 §3.2.5: match lengths of symbols 257..285 and distances of codes 0..29.
const uint16_t kLengthBase[29] = {3,  4,  5,  6,  7,  8,  9,  10, 11,  13,  15,  17,  19,  23, 27,
                                  31, 35, 43, 51, 59, 67, 83, 99, 115, 131, 163, 195, 227, 258};
const uint8_t kLengthExtra[29] = {0, 0, 0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 2, 2, 2, 2, 3, 3, 3, 3, 4, 4, 4, 4, 5, 5, 5, 5, 0};
const uint16_t kDistanceBase[30] = {1,   2,   3,   4,   5,   7,    9,    13,   17,   25,   33,   49,   65,    97,    129,
                                    193, 257, 385, 513, 769, 1025, 1537, 2049, 3073, 4097, 6145, 8193, 12289, 16385, 24577};
const uint8_t kDistanceExtra[30] = {0, 0, 0, 0, 1, 1, 2, 2, 3, 3, 4, 4, 5, 5, 6, 6, 7, 7, 8, 8, 9, 9, 10, 10, 11, 11, 12, 12, 13, 13};

struct Walk {
    Bits in;
    uint64_t out = 0, max_output;

    std::string where() const { return strfmt("at byte %llu of the compressed pixel data", (unsigned long long)(in.pos >> 3)); }

    // Counts `bytes` more output; true once it is over the limit.
    bool grew(uint64_t bytes) {
        out += bytes;
        return out > max_output;
    }
    std::string too_big() const {
        return strfmt("corrupt PNG: the compressed pixel data inflates to more than %llu bytes, more than the "
                      "image's size allows",
                      (unsigned long long)max_output);
    }

    std::string stored_block() {
        in.pos = (in.pos + 7) & ~uint64_t(7);
        const uint32_t len = in.take(16), nlen = in.take(16);
        if (in.past_end()) return "truncated PNG: the compressed pixel data ends inside a block header";
        if (len != (~nlen & 0xFFFFu)) return "corrupt PNG: a stored block's length check fails " + where();
        in.pos += uint64_t(len) * 8;
        return grew(len) ? too_big() : "";
    }

    // Symbols up to the end-of-block code.
    std::string coded_block(const Code& literals, const Code& distances) {
        for (;;) {
            if (in.past_end()) return "truncated PNG: the compressed pixel data ends inside a block";
            const int sym = decode(in, literals);
            if (sym < 0) return "corrupt PNG: an undefined literal/length code " + where();
            if (sym < 256) {
                if (grew(1)) return too_big();
                continue;
            }
            if (sym == 256) return "";
            if (sym > 285)
                return strfmt("corrupt PNG: length code %d, which deflate does not define, %s", sym, where().c_str());
            const uint32_t len = kLengthBase[sym - 257] + in.take(kLengthExtra[sym - 257]);
            const int dcode = decode(in, distances);
            if (dcode < 0) return "corrupt PNG: an undefined distance code " + where();
            if (dcode > 29)
                return strfmt("corrupt PNG: distance code %d, which deflate does not define, %s", dcode, where().c_str());
            const uint32_t dist = kDistanceBase[dcode] + in.take(kDistanceExtra[dcode]);
            if (dist > out)
                return strfmt("corrupt PNG: a match reaches %u bytes back, only %llu are decoded, %s", dist,
                              (unsigned long long)out, where().c_str());
            if (grew(len)) return too_big();
        }
    }

    // RFC 1951 §3.2.7: the code lengths, themselves Huffman-coded, then the block.
    std::string dynamic_block() {
        const unsigned nlit = in.take(5) + 257, ndist = in.take(5) + 1, nlen = in.take(4) + 4;
        if (nlit > 286 || ndist > 30)
            return strfmt("corrupt PNG: a block header claims %u literal/length and %u distance codes; deflate has "
                          "286 and 30",
                          nlit, ndist);
        static const uint8_t order[19] = {16, 17, 18, 0, 8, 7, 9, 6, 10, 5, 11, 4, 12, 3, 13, 2, 14, 1, 15};
        uint8_t len_lengths[19] = {};
        for (unsigned i = 0; i < nlen; ++i) len_lengths[order[i]] = uint8_t(in.take(3));
        Code lengths_code;
        if (!build_code(len_lengths, 19, lengths_code))
            return "corrupt PNG: a block's code-length code is over-subscribed " + where();
        uint8_t lengths[286 + 30] = {};
        for (unsigned i = 0; i < nlit + ndist;) {
            if (in.past_end()) return "truncated PNG: the compressed pixel data ends inside a block header";
            const int sym = decode(in, lengths_code);
            if (sym < 0) return "corrupt PNG: an undefined code-length code " + where();
            if (sym < 16) {
                lengths[i++] = uint8_t(sym);
                continue;
            }
            if (sym == 16 && i == 0) return "corrupt PNG: a block's code lengths repeat one before the first " + where();
            const uint8_t value = sym == 16 ? lengths[i - 1] : 0;
            const unsigned repeat = sym == 16 ? 3 + in.take(2) : sym == 17 ? 3 + in.take(3) : 11 + in.take(7);
            if (i + repeat > nlit + ndist) return "corrupt PNG: a block's code lengths run past their count " + where();
            std::fill(lengths + i, lengths + i + repeat, value);
            i += repeat;
        }
        if (lengths[256] == 0) return "corrupt PNG: a block without an end-of-block code " + where();
        Code literals, distances;
        if (!build_code(lengths, nlit, literals) || !build_code(lengths + nlit, ndist, distances))
            return "corrupt PNG: a block's Huffman code is over-subscribed " + where();
        return coded_block(literals, distances);
    }
};

// RFC 1951 §3.2.6, built once.
struct FixedCodes {
    Code literals, distances;
    FixedCodes() {
        uint8_t lit[288], dist[32];
        std::fill(lit, lit + 144, 8);
        std::fill(lit + 144, lit + 256, 9);
        std::fill(lit + 256, lit + 280, 7);
        std::fill(lit + 280, lit + 288, 8);
        std::fill(dist, dist + 32, 5);
        build_code(lit, 288, literals);
        build_code(dist, 32, distances);
    }
};

} // namespace

std::string deflate_fault(const uint8_t* data, size_t size, size_t start, uint64_t max_output) {
    static const FixedCodes fixed;
    Walk w{Bits{data, size, uint64_t(start) * 8}, 0, max_output};
    for (bool last = false; !last;) {
        last = w.in.take(1) != 0;
        const unsigned type = w.in.take(2);
        std::string fault;
        if (type == 0)
            fault = w.stored_block();
        else if (type == 1)
            fault = w.coded_block(fixed.literals, fixed.distances);
        else if (type == 2)
            fault = w.dynamic_block();
        else
            fault = "corrupt PNG: a block of the reserved type 3 " + w.where();
        if (!fault.empty()) return fault;
        if (w.in.past_end()) return "truncated PNG: the compressed pixel data ends inside a block";
    }
    return "";
}

} // namespace dd
