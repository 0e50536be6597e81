// AVX-512 VNNI int8 micro-kernel (qgemm.h): vpdpbusd, 16 int32 column sums per zmm, a 6 x 32
// register tile. The code, the layout and the offset correction for Q8_0 are in qgemm_avx512.h.
// Built with the AVX-512 flags plus -mavx512vnni (CMakeLists.txt); the dispatcher (qgemm.cpp)
// picks it only where cpu::vnni_active().
#include "qgemm_avx512.h"

namespace dd::cpu::qgemm {

Kernel kernel_avx512_vnni() { return Kernel{kWidth, kMr, kGr, tile<true>, "avx512-vnni"}; }

} // namespace dd::cpu::qgemm
