// A tiny built-in bitmap font for the plot's labels: 5x7 glyphs for digits, capital letters
// (lower case is drawn as upper case) and the punctuation numbers and type names need.
#pragma once
#include <cstdint>

namespace ddqe {

constexpr int kGlyphW = 5, kGlyphH = 7;

// Row r (0 = top) of the glyph for c: bit 4 is the leftmost pixel. Unknown characters get '?'.
uint8_t glyph_row(char c, int r);

} // namespace ddqe
