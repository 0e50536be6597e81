// The error-against-size scatter plot (PNG): one labelled point per variant.
#pragma once
#include <cmath>
#include <string>
#include <vector>

#include "canvas.h"

namespace ddqe {

struct PlotPoint {
    double x, y;
    std::string label;
    double y2 = NAN;  // optional second value at the same x: a hollow ring tied to the point
};

struct PlotSpec {
    std::string title, x_label, y_label;
    std::vector<PlotPoint> points;
    std::string y_name, y2_name;  // legend entries for y (filled) and y2 (hollow), when y2 is used
};

// Linear x; y linear from 0, or logarithmic when the positive values span more than a decade
// and a half (points with y = 0 then sit on the bottom edge, labelled as such). Points with
// equal coordinates are drawn once, their labels joined with '='.
Canvas render_plot(const PlotSpec& spec, int width = 900, int height = 560);
void write_plot_png(const std::string& path, const PlotSpec& spec);

} // namespace ddqe
