// Structural checks on JPEG and PNG bytes before stb_image decodes them. Debian's stb_image
// (2.27) trusts fields that a hostile or damaged file can set so that it writes out of bounds,
// hands out uninitialised memory as pixels, or decodes a cut-off file as grey; these walks
// refuse such files first. Each returns "" for bytes that pass (or are not of its format,
// which stb then reports) and otherwise what is wrong, for the caller's error message.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace dd {

bool is_png(const uint8_t* d, size_t n);

// The marker segments of a JPEG, read as stb reads them:
//  * a Huffman table defines at most 256 codes (stb 2.27 writes past its tables otherwise);
//  * every scan uses only Huffman and quantisation tables defined before it (stb would read
//    uninitialised ones);
//  * under a restart interval (DRI), a scan's data holds a restart marker after every interval
//    but the last (stb stops at the first one missing and returns the rest undecoded). With
//    the count right but a marker misplaced, stb either fails at its next marker or, for a
//    marker that comes early, decodes zeros for the rest of that interval: wrong pixels, but
//    the same every run;
//  * an end-of-image marker follows the last scan (stb decodes a cut-off scan as grey), and
//    by then a scan has decoded every component of the frame (stb would hand out the
//    uninitialised planes as pixels).
std::string jpeg_fault(const uint8_t* d, size_t n);

// The chunk list of a PNG: each chunk fits in what is left of the file (stb grows its buffer to
// a chunk's claimed length, up to 2 GB, before it finds the bytes missing) and IEND ends it.
// The IDAT chunks' zlib stream must pass deflate_fault (pipeline/deflate_check.h) and inflate
// to at most twice the bytes the header's size and format need, plus 64 KiB.
std::string png_fault(const uint8_t* d, size_t n);

} // namespace dd
