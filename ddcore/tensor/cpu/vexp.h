// Array entry points of the SIMD exp approximations (vexp_<isa>.h), for tests and for kernels
// in baseline files that want a fast exp without intrinsics. y may equal x.
#pragma once
#include <cstdint>

namespace dd::cpu::vexp {

#if defined(DD_ARCH_X86)
void exp_avx2(const float* x, float* y, int64_t n);
void exp2_avx2(const float* x, float* y, int64_t n);
void exp_avx512(const float* x, float* y, int64_t n);
void exp2_avx512(const float* x, float* y, int64_t n);
#endif
#if defined(DD_ARCH_ARM64)
void exp_neon(const float* x, float* y, int64_t n);
void exp2_neon(const float* x, float* y, int64_t n);
#endif

} // namespace dd::cpu::vexp
