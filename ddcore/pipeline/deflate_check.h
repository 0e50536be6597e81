// A walk over a DEFLATE stream (RFC 1951) that decodes its codes without keeping the output:
// PNG pixel data is checked with it before stb_image inflates it. stb 2.27 takes distance
// codes 30 and 31, which deflate does not define, as a distance of 0 and so copies bytes it
// never wrote into the image; it also inflates whatever the data expands to before it compares
// the size with the image's (a few kilobytes can claim gigabytes).
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace dd {

// The stream starts `start` bytes into `data` (after a zlib header); offsets in messages count
// from `data`. "" if the stream's blocks decode with defined codes only, every match refers to
// bytes already produced, the final block ends inside the data and the output stays within
// `max_output` bytes; otherwise what is wrong ("corrupt PNG: ..."), for the caller's message.
// Bytes after the final block (zlib's checksum) are not read.
std::string deflate_fault(const uint8_t* data, size_t size, size_t start, uint64_t max_output);

} // namespace dd
