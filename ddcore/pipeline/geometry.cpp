#include "pipeline/geometry.h"

#include <cmath>

#include "tensor/error.h"

namespace dd {

Mat4d to_double(const Mat4& m) {
    Mat4d r;
    for (int i = 0; i < 16; ++i) r[i] = m[i];
    return r;
}

Mat4 to_float(const Mat4d& m) {
    Mat4 r;
    for (int i = 0; i < 16; ++i) r[i] = float(m[i]);
    return r;
}

Mat4d mul(const Mat4d& a, const Mat4d& b) {
    Mat4d r{};
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            double s = 0;
            for (int k = 0; k < 4; ++k) s += a[i * 4 + k] * b[k * 4 + j];
            r[i * 4 + j] = s;
        }
    return r;
}

Mat4d identity4d() {
    Mat4d r{};
    r[0] = r[5] = r[10] = r[15] = 1;
    return r;
}

Mat4d inverse_general(const Mat4d& m, const std::string& what) {
    double a[4][8];
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            a[i][j] = m[i * 4 + j];
            a[i][j + 4] = i == j ? 1.0 : 0.0;
        }
    double scale = 0;
    for (double v : m) scale = std::fmax(scale, std::fabs(v));
    for (int c = 0; c < 4; ++c) {
        int p = c;
        for (int r = c + 1; r < 4; ++r)
            if (std::fabs(a[r][c]) > std::fabs(a[p][c])) p = r;
        if (!(std::fabs(a[p][c]) > 1e-12 * scale)) fail("%s: the 4x4 matrix is singular", what.c_str());
        if (p != c)
            for (int j = 0; j < 8; ++j) std::swap(a[p][j], a[c][j]);
        const double inv = 1.0 / a[c][c];
        for (int j = 0; j < 8; ++j) a[c][j] *= inv;
        for (int r = 0; r < 4; ++r) {
            if (r == c || a[r][c] == 0) continue;
            const double f = a[r][c];
            for (int j = 0; j < 8; ++j) a[r][j] -= f * a[c][j];
        }
    }
    Mat4d r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r[i * 4 + j] = a[i][j + 4];
    return r;
}

Mat4 rigid_inverse(const Mat4& m) {
    // float32 throughout, like the reference's torch affine_inverse on float32 tensors.
    Mat4 r{};
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) r[i * 4 + j] = m[j * 4 + i];
    for (int i = 0; i < 3; ++i) {
        float s = 0;
        for (int k = 0; k < 3; ++k) s += r[i * 4 + k] * m[k * 4 + 3];
        r[i * 4 + 3] = -s;
    }
    r[15] = 1;
    return r;
}

Mat4d transform_from_quaternion(const std::array<double, 3>& t, const std::array<double, 4>& q,
                                const std::string& what) {
    const double n = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    if (!(n > 0) || !std::isfinite(n)) fail("%s: the rotation quaternion is zero or not finite", what.c_str());
    const double w = q[0] / n, x = q[1] / n, y = q[2] / n, z = q[3] / n;
    Mat4d m = identity4d();
    m[0] = 1 - 2 * (y * y + z * z); m[1] = 2 * (x * y - w * z);     m[2] = 2 * (x * z + w * y);
    m[4] = 2 * (x * y + w * z);     m[5] = 1 - 2 * (x * x + z * z); m[6] = 2 * (y * z - w * x);
    m[8] = 2 * (x * z - w * y);     m[9] = 2 * (y * z + w * x);     m[10] = 1 - 2 * (x * x + y * y);
    m[3] = t[0]; m[7] = t[1]; m[11] = t[2];
    return m;
}

std::string pose_problem(const Mat4& m) {
    for (int i = 0; i < 16; ++i)
        if (!std::isfinite(m[i])) return strfmt("element [%d][%d] is not finite", i / 4, i % 4);
    // Poses computed by a float inverse carry ~1e-8 in the last row; accept rounding noise.
    const float tol = 1e-5f;
    if (std::fabs(m[12]) > tol || std::fabs(m[13]) > tol || std::fabs(m[14]) > tol || std::fabs(m[15] - 1) > tol)
        return strfmt("the last row must be 0 0 0 1, got %g %g %g %g", m[12], m[13], m[14], m[15]);
    double err = 0;
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 3; ++j) {
            double d = 0;  // (RᵀR)_ij
            for (int k = 0; k < 3; ++k) d += double(m[k * 4 + i]) * m[k * 4 + j];
            err = std::fmax(err, std::fabs(d - (i == j ? 1.0 : 0.0)));
        }
    if (err > 1e-3) return strfmt("the rotation part is not orthonormal (max |RᵀR − I| = %.3g)", err);
    const double det = double(m[0]) * (double(m[5]) * m[10] - double(m[6]) * m[9]) -
                       double(m[1]) * (double(m[4]) * m[10] - double(m[6]) * m[8]) +
                       double(m[2]) * (double(m[4]) * m[9] - double(m[5]) * m[8]);
    if (det < 0) return "the rotation part is a reflection (determinant −1)";
    // Metres: anything farther is a unit or parsing mistake, and its inverse loses the rotation
    // to rounding (the 4x4 inverse would call it singular).
    const double reach = std::fmax(std::fabs(m[3]), std::fmax(std::fabs(m[7]), std::fabs(m[11])));
    if (reach > kMaxTranslation)
        return strfmt("the translation (%g, %g, %g) is beyond %g m from the origin (poses are in metres)", m[3], m[7],
                      m[11], kMaxTranslation);
    return {};
}

std::string intrinsics_problem(const std::array<float, 9>& K) {
    for (int i = 0; i < 9; ++i)
        if (!std::isfinite(K[i])) return strfmt("element [%d][%d] is not finite", i / 3, i % 3);
    if (!(K[0] > 0) || !(K[4] > 0)) return strfmt("fx and fy must be positive, got fx = %g, fy = %g", K[0], K[4]);
    if (K[3] != 0 || K[6] != 0 || K[7] != 0 || K[8] != 1)
        return strfmt("expected rows [fx s cx] [0 fy cy] [0 0 1], got second row %g %g %g and last row %g %g %g",
                      K[3], K[4], K[5], K[6], K[7], K[8]);
    return {};
}

} // namespace dd
