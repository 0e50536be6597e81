// The per-ISA activation loops behind activation() and swiglu() (activation.cpp).
#pragma once
#include <cstdint>

#include "kernels.h"

namespace dd::cpu::act {

struct Table {
    void (*run)(Activation f, const float* x, float* y, int64_t n);
    void (*swiglu)(const float* gate, const float* up, float* y, int64_t n);
};

#if defined(DD_ARCH_X86)
const Table& table_avx2();
const Table& table_avx512();
#endif
#if defined(DD_ARCH_ARM64)
const Table& table_neon();
#endif

} // namespace dd::cpu::act
