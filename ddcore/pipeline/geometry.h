// Small 4x4 / 3x3 matrix helpers for camera poses (row-major, OpenCV camera axes). Poses are
// stored as float32 like the reference; products and inverses are evaluated in double and
// rounded once, so composing two float32 poses loses no more than one rounding.
#pragma once
#include <array>
#include <string>

namespace dd {

using Mat4 = std::array<float, 16>;
using Mat4d = std::array<double, 16>;

Mat4d to_double(const Mat4& m);
Mat4 to_float(const Mat4d& m);
Mat4d mul(const Mat4d& a, const Mat4d& b);
Mat4d identity4d();

// General 4x4 inverse (Gauss-Jordan with partial pivoting, double); dd::Error naming `what`
// when the matrix is singular.
Mat4d inverse_general(const Mat4d& m, const std::string& what);
// [R | t] -> [Rᵀ | −Rᵀt], the inverse of a rigid transform.
Mat4 rigid_inverse(const Mat4& m);

// Rigid transform from a translation and a unit quaternion (w, x, y, z), as pyquaternion's
// rotation_matrix (the quaternion is normalised first). dd::Error naming `what` for a zero
// quaternion.
Mat4d transform_from_quaternion(const std::array<double, 3>& t, const std::array<double, 4>& wxyz,
                                const std::string& what);

// The farthest a pose may sit from the world origin, in metres (a million km).
constexpr double kMaxTranslation = 1e9;
// Empty when m is a usable camera pose (finite, last row 0 0 0 1, orthonormal rotation with
// det +1 within 1e-3, translation within kMaxTranslation); otherwise the reason, for an error
// message.
std::string pose_problem(const Mat4& m);
// Empty when K is a usable pinhole matrix (finite, fx > 0, fy > 0, last row 0 0 1).
std::string intrinsics_problem(const std::array<float, 9>& K);

} // namespace dd
