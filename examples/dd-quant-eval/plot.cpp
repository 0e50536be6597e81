#include "plot.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <utility>

#include "pipeline/image_write.h"
#include "tensor/error.h"

namespace ddqe {

namespace {

const Rgb kWhite{255, 255, 255}, kBlack{0, 0, 0}, kGrid{215, 215, 215}, kGrey{90, 90, 90};
const Rgb kPalette[] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {148, 103, 189}, {255, 127, 14},
                        {140, 86, 75},  {227, 119, 194}, {23, 190, 207}, {188, 189, 34}};

// A step of 1, 2 or 5 x 10^k giving about `n` intervals over `span`.
double nice_step(double span, int n) {
    const double raw = span / n, p = std::pow(10.0, std::floor(std::log10(raw)));
    const double f = raw / p;
    return (f < 1.5 ? 1 : f < 3.5 ? 2 : f < 7.5 ? 5 : 10) * p;
}

std::string tick_label(double v) {
    if (v == 0) return "0";
    return dd::strfmt("%g", v);
}

struct Axis {
    double lo, hi;
    bool log;
    int p0, p1;  // pixel of lo and of hi
    double to_px(double v) const {
        const double t = log ? (std::log10(v) - lo) / (hi - lo) : (v - lo) / (hi - lo);
        return p0 + t * (p1 - p0);
    }
};

} // namespace

namespace {

// Variants with identical results (a K-quant that fell back to the type it falls back to) share
// one point, labelled "A=B".
PlotSpec merge_equal_points(const PlotSpec& in) {
    PlotSpec out = in;
    out.points.clear();
    for (const PlotPoint& p : in.points) {
        auto same = std::find_if(out.points.begin(), out.points.end(),
                                 [&](const PlotPoint& q) {
                                     return q.x == p.x && q.y == p.y && (q.y2 == p.y2 || (std::isnan(q.y2) && std::isnan(p.y2)));
                                 });
        if (same == out.points.end()) out.points.push_back(p);
        else same->label += "=" + p.label;
    }
    return out;
}

} // namespace

Canvas render_plot(const PlotSpec& spec_in, int width, int height) {
    const PlotSpec spec = merge_equal_points(spec_in);
    Canvas c(width, height, kWhite);
    const int left = 100, right = width - 30, top = 60, bottom = height - 70;
    c.text((width - Canvas::text_width(spec.title, 2)) / 2, 18, spec.title, kBlack, 2);

    double xmin = INFINITY, xmax = -INFINITY, ymin_pos = INFINITY, ymax = 0;
    bool any_y2 = false;
    for (const PlotPoint& p : spec.points) {
        if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
        xmin = std::min(xmin, p.x);
        xmax = std::max(xmax, p.x);
        for (double y : {p.y, p.y2}) {
            if (!std::isfinite(y)) continue;
            ymax = std::max(ymax, y);
            if (y > 0) ymin_pos = std::min(ymin_pos, y);
        }
        any_y2 |= std::isfinite(p.y2);
    }
    if (!std::isfinite(xmin)) {
        xmin = 0;
        xmax = 32;
    }
    if (xmax - xmin < 1) {  // one point (or all at one size): a unit-wide axis around it
        xmin -= 0.5;
        xmax += 0.5;
    }
    const double xstep = nice_step(xmax - xmin, 8);
    Axis ax{std::floor(xmin / xstep) * xstep, std::ceil(xmax / xstep) * xstep, false, left, right};
    if (ax.hi - xmax < 0.04 * (ax.hi - ax.lo)) ax.hi += xstep;  // room for the last label

    const bool log_y = ymax > 0 && std::isfinite(ymin_pos) && ymax / ymin_pos > 30;
    Axis ay{0, ymax > 0 ? ymax * 1.1 : 1.0, false, bottom, top};
    if (log_y) ay = Axis{std::floor(std::log10(ymin_pos)) - 0.3, std::ceil(std::log10(ymax)), true, bottom - 14, top};

    // Grid, ticks and tick labels.
    for (double v = ax.lo; v <= ax.hi + 1e-9 * xstep; v += xstep) {
        const int px = int(std::lround(ax.to_px(v)));
        c.dashed_vline(px, top, bottom, kGrid);
        c.line(px, bottom, px, bottom + 5, kBlack);
        const std::string s = tick_label(std::round(v / xstep) * xstep);
        c.text(px - Canvas::text_width(s) / 2, bottom + 10, s, kBlack);
    }
    auto y_tick = [&](double v, const std::string& s) {
        const int py = int(std::lround(ay.to_px(v)));
        c.dashed_hline(left, right, py, kGrid);
        c.line(left - 5, py, left, py, kBlack);
        c.text(left - 9 - Canvas::text_width(s), py - 3, s, kBlack);
    };
    if (log_y) {
        for (int e = int(std::ceil(ay.lo)); e <= int(ay.hi); ++e) y_tick(std::pow(10.0, e), dd::strfmt("1E%d", e));
        c.text(left - 9 - Canvas::text_width("0"), bottom - 3, "0", kBlack);
    } else {
        const double ystep = nice_step(ay.hi, 6);
        for (double v = 0; v <= ay.hi + 1e-9 * ystep; v += ystep) y_tick(v, tick_label(std::round(v / ystep) * ystep));
    }
    c.line(left, top, left, bottom, kBlack);
    c.line(left, bottom, right, bottom, kBlack);
    c.text((left + right - Canvas::text_width(spec.x_label, 2)) / 2, height - 32, spec.x_label, kBlack, 2);
    c.text_up(18, (top + bottom + Canvas::text_width(spec.y_label, 2)) / 2, spec.y_label, kBlack, 2);

    // Points first, then each label at the first spot near its point that overlaps no label
    // placed before it (further out the more crowded the neighbourhood), with a leader line.
    struct Box {
        int x0, y0, x1, y1;
        bool hits(const Box& o) const { return x0 < o.x1 && o.x0 < x1 && y0 < o.y1 && o.y0 < y1; }
    };
    std::vector<Box> placed;
    std::vector<std::pair<int, int>> at(spec.points.size(), {-1, -1});
    for (size_t i = 0; i < spec.points.size(); ++i) {
        const PlotPoint& p = spec.points[i];
        if (!std::isfinite(p.x) || !std::isfinite(p.y)) continue;
        auto y_px = [&](double y) { return int(std::lround(log_y && y <= 0 ? bottom : ay.to_px(y))); };
        at[i] = {int(std::lround(ax.to_px(p.x))), y_px(p.y)};
        const Rgb col = kPalette[i % (sizeof kPalette / sizeof kPalette[0])];
        if (std::isfinite(p.y2)) {
            const int py2 = y_px(p.y2);
            c.line(at[i].first, at[i].second, at[i].first, py2, col);
            c.ring(at[i].first, py2, 5, col);
            placed.push_back({at[i].first - 6, py2 - 6, at[i].first + 6, py2 + 6});
        }
        c.disc(at[i].first, at[i].second, 5, col);
        placed.push_back({at[i].first - 6, at[i].second - 6, at[i].first + 6, at[i].second + 6});
    }
    if (any_y2) {  // legend, top right inside the frame
        const int w = std::max(Canvas::text_width(spec.y_name), Canvas::text_width(spec.y2_name)) + 24;
        const int x0 = right - w - 6, y0 = top + 6;
        c.disc(x0 + 6, y0 + 4, 4, kGrey);
        c.text(x0 + 16, y0 + 1, spec.y_name, kBlack);
        c.ring(x0 + 6, y0 + 18, 4, kGrey);
        c.text(x0 + 16, y0 + 15, spec.y2_name, kBlack);
        placed.push_back({x0 - 2, y0 - 2, right, y0 + 26});
    }
    for (size_t i = 0; i < spec.points.size(); ++i) {
        if (at[i].first < 0) continue;
        const auto [px, py] = at[i];
        const int w = Canvas::text_width(spec.points[i].label), h = Canvas::text_height();
        Box best{px + 8, py - 16, px + 8 + w, py - 16 + h};
        bool found = false;
        for (int ring = 0; ring < 12 && !found; ++ring) {
            const int dy = 12 * ring;
            for (int side = 0; side < 4 && !found; ++side) {
                const int x = side % 2 ? px - 10 - w : px + 10;
                const int y = side < 2 ? py - 16 - dy : py + 8 + dy;
                const Box b{x - 1, y - 1, x + w + 1, y + h + 1};
                if (b.x0 < left || b.x1 > width - 2 || b.y0 < top - 20 || b.y1 > bottom + 1) continue;
                bool clear = true;
                for (const Box& o : placed) clear = clear && !b.hits(o);
                if (clear) {
                    best = b;
                    found = true;
                }
            }
        }
        placed.push_back(best);
        const int lx = best.x0 + 1, ly = best.y0 + 1;
        if (std::abs(ly + h / 2 - py) > 14) c.line(px, py, lx < px ? lx + w : lx, ly + h / 2, kGrid);
        c.text(lx, ly, spec.points[i].label, kGrey);
    }
    return c;
}

void write_plot_png(const std::string& path, const PlotSpec& spec) {
    const Canvas c = render_plot(spec);
    dd::write_png_rgb8(path, c.pixels().data(), c.width(), c.height());
}

} // namespace ddqe
