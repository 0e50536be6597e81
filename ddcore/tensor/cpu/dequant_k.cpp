// Run-time choice of the K-quant dequantizer (dequant_k.h).
#include "dequant_k.h"

#include "../quant.h"
#include "kernels.h"

namespace dd::cpu {

void dequantize_row_simd(DType t, const void* src, float* y, int64_t n) {
    dequant_k::Table tab{nullptr, nullptr, nullptr};
    switch (active_isa()) {
#if defined(DD_ARCH_X86)
    case Isa::Avx512: tab = dequant_k::table_avx512(); break;
    case Isa::Avx2: tab = dequant_k::table_avx2(); break;
#endif
#if defined(DD_ARCH_ARM64)
    case Isa::Neon: tab = dequant_k::table_neon(); break;
#endif
    default: break;
    }
    const dequant_k::Fn fn = t == DType::Q4_K ? tab.q4_k : t == DType::Q5_K ? tab.q5_k
                           : t == DType::Q6_K ? tab.q6_k : nullptr;
    if (fn && n % QK_K == 0) return fn(src, y, n);
    dequantize_row(t, src, y, n);
}

} // namespace dd::cpu
