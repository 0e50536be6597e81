// An RGB8 raster with the few drawing primitives the plot needs.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace ddqe {

struct Rgb {
    uint8_t r, g, b;
};

class Canvas {
public:
    Canvas(int width, int height, Rgb background);
    int width() const { return w_; }
    int height() const { return h_; }
    const std::vector<uint8_t>& pixels() const { return px_; }  // row-major RGBRGB…

    void set(int x, int y, Rgb c);  // clipped to the canvas
    void line(int x0, int y0, int x1, int y1, Rgb c);
    void dashed_hline(int x0, int x1, int y, Rgb c);
    void dashed_vline(int x, int y0, int y1, Rgb c);
    void disc(int cx, int cy, int radius, Rgb c);
    void ring(int cx, int cy, int radius, Rgb c);  // two pixels thick
    // Text with its top-left corner at (x, y), each font pixel drawn as scale x scale.
    void text(int x, int y, const std::string& s, Rgb c, int scale = 1);
    // The same turned 90 degrees counter-clockwise (reads bottom to top), for a y-axis title.
    void text_up(int x, int y, const std::string& s, Rgb c, int scale = 1);
    static int text_width(const std::string& s, int scale = 1);
    static int text_height(int scale = 1);

private:
    int w_, h_;
    std::vector<uint8_t> px_;
};

} // namespace ddqe
