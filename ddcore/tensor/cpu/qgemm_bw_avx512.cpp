// AVX-512BW int8 micro-kernel (qgemm.h) for AVX-512 CPUs without VNNI (Skylake-SP): AVX2's
// vpmaddubsw + vpmaddwd arithmetic on zmm, same 6 x 32 tile and layout as the VNNI kernel
// (qgemm_avx512.h). Built with the plain AVX-512 flags, no -mavx512vnni.
#include "qgemm_avx512.h"

namespace dd::cpu::qgemm {

Kernel kernel_avx512bw() { return Kernel{kWidth, kMr, kGr, tile<false>, "avx512bw"}; }

} // namespace dd::cpu::qgemm
