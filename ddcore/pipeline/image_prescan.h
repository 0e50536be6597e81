// Structural checks on JPEG and PNG bytes before stb_image decodes them. Debian's stb_image
// (2.27) trusts fields that a hostile or damaged file can set so that it writes or reads out of
// bounds, or decodes a cut-off file as grey; these walks refuse such files first. Each returns
// "" for bytes that pass (or are not of its format, which stb then reports) and otherwise what
// is wrong, for the caller's error message.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>

namespace dd {

bool is_png(const uint8_t* d, size_t n);

// The marker segments of a JPEG, read as stb reads them:
//  * a Huffman table defines at most 256 codes (stb 2.27 writes past its tables otherwise) and a
//    DC table's symbols are at most 15 (coefficient magnitudes; stb indexes a 16-entry table);
//  * every component's sampling factors divide the largest ones (stb's upsamplers read past
//    their rows otherwise);
//  * every scan uses only Huffman tables defined before it (stb would read uninitialised ones);
//  * an end-of-image marker follows the last scan (stb decodes a cut-off scan as grey).
std::string jpeg_fault(const uint8_t* d, size_t n);

// The chunk list of a PNG: each chunk fits in what is left of the file (stb grows its buffer to
// a chunk's claimed length, up to 2 GB, before it finds the bytes missing) and IEND ends it.
std::string png_fault(const uint8_t* d, size_t n);

} // namespace dd
