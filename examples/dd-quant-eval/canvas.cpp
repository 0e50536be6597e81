#include "canvas.h"

#include <cstdlib>

#include "font5x7.h"

namespace ddqe {

Canvas::Canvas(int width, int height, Rgb bg) : w_(width), h_(height), px_(size_t(width) * size_t(height) * 3) {
    for (size_t i = 0; i < px_.size(); i += 3) {
        px_[i] = bg.r;
        px_[i + 1] = bg.g;
        px_[i + 2] = bg.b;
    }
}

void Canvas::set(int x, int y, Rgb c) {
    if (x < 0 || y < 0 || x >= w_ || y >= h_) return;
    uint8_t* p = &px_[(size_t(y) * size_t(w_) + size_t(x)) * 3];
    p[0] = c.r;
    p[1] = c.g;
    p[2] = c.b;
}

void Canvas::line(int x0, int y0, int x1, int y1, Rgb c) {
    // Bresenham: every step moves one pixel along the major axis.
    const int dx = std::abs(x1 - x0), dy = -std::abs(y1 - y0);
    const int sx = x0 < x1 ? 1 : -1, sy = y0 < y1 ? 1 : -1;
    int err = dx + dy;
    for (;;) {
        set(x0, y0, c);
        if (x0 == x1 && y0 == y1) return;
        const int e2 = 2 * err;
        if (e2 >= dy) {
            err += dy;
            x0 += sx;
        }
        if (e2 <= dx) {
            err += dx;
            y0 += sy;
        }
    }
}

void Canvas::dashed_hline(int x0, int x1, int y, Rgb c) {
    for (int x = x0; x <= x1; ++x)
        if ((x - x0) % 6 < 3) set(x, y, c);
}

void Canvas::dashed_vline(int x, int y0, int y1, Rgb c) {
    for (int y = y0; y <= y1; ++y)
        if ((y - y0) % 6 < 3) set(x, y, c);
}

void Canvas::disc(int cx, int cy, int r, Rgb c) {
    for (int y = -r; y <= r; ++y)
        for (int x = -r; x <= r; ++x)
            if (x * x + y * y <= r * r + r) set(cx + x, cy + y, c);
}

void Canvas::ring(int cx, int cy, int r, Rgb c) {
    for (int y = -r; y <= r; ++y)
        for (int x = -r; x <= r; ++x) {
            const int d = x * x + y * y;
            if (d <= r * r + r && d >= (r - 2) * (r - 2)) set(cx + x, cy + y, c);
        }
}

int Canvas::text_width(const std::string& s, int scale) { return int(s.size()) * (kGlyphW + 1) * scale; }
int Canvas::text_height(int scale) { return kGlyphH * scale; }

void Canvas::text(int x, int y, const std::string& s, Rgb c, int scale) {
    for (size_t i = 0; i < s.size(); ++i) {
        const int gx = x + int(i) * (kGlyphW + 1) * scale;
        for (int r = 0; r < kGlyphH; ++r) {
            const uint8_t bits = glyph_row(s[i], r);
            for (int col = 0; col < kGlyphW; ++col) {
                if (!(bits & (1 << (kGlyphW - 1 - col)))) continue;
                for (int a = 0; a < scale; ++a)
                    for (int b = 0; b < scale; ++b) set(gx + col * scale + b, y + r * scale + a, c);
            }
        }
    }
}

void Canvas::text_up(int x, int y, const std::string& s, Rgb c, int scale) {
    // Glyph pixel (col, row) of character i lands at (x + row, y - (i * 6 + col)).
    for (size_t i = 0; i < s.size(); ++i) {
        const int gy = y - int(i) * (kGlyphW + 1) * scale;
        for (int r = 0; r < kGlyphH; ++r) {
            const uint8_t bits = glyph_row(s[i], r);
            for (int col = 0; col < kGlyphW; ++col) {
                if (!(bits & (1 << (kGlyphW - 1 - col)))) continue;
                for (int a = 0; a < scale; ++a)
                    for (int b = 0; b < scale; ++b) set(x + r * scale + a, gy - col * scale - b, c);
            }
        }
    }
}

} // namespace ddqe
