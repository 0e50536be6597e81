// Polynomial coefficients shared by the SIMD exp/exp2 approximations (vexp_<isa>.h).
// Both reduce x to 2^n * p(f) with n = floor, so p covers one octave: relative minimax error
// 7e-9 (2^f on [0,1)) and 1.1e-8 (e^r on [0,ln2)) with these float coefficients, ~0.1 ulp,
// leaving the Horner rounding (< 1 ulp) as the main error. Fitted by Remez (degree 6).
#pragma once

namespace dd::cpu::vexp {

// 2^f, f in [0, 1): c[0] + c[1] f + ... + c[6] f^6
constexpr float kExp2[7] = {1.000000000e+00f, 6.931470037e-01f, 2.402298301e-01f, 5.548334122e-02f,
                            9.678840637e-03f, 1.243968727e-03f, 2.170225489e-04f};
// e^r, r in [0, ln2)
constexpr float kExp[7] = {1.000000000e+00f, 9.999997020e-01f, 5.000069141e-01f, 1.666043103e-01f,
                           4.192967713e-02f, 7.774673868e-03f, 1.956825610e-03f};

constexpr float kLog2e = 1.44269504088896341f;
// ln2 split so that n * kLn2Hi is exact for |n| < 2^11 (Cody-Waite reduction).
constexpr float kLn2Hi = 0.693145751953125f;
constexpr float kLn2Lo = 1.428606765330187045e-6f;
// Inputs are clamped here first (NaN passes through): beyond it the result is 0 or inf anyway,
// and clamping keeps -inf from producing inf - inf.
constexpr float kExp2Clamp = 160.0f;
constexpr float kExpClamp = 110.0f;

} // namespace dd::cpu::vexp
