// Internal interface between the attention driver (attention.cpp) and its per-ISA tile kernels.
// The driver checks arguments, resolves batch/head/group offsets into plain row pointers and
// hands each kernel one query tile of one (batch, head) at a time.
#pragma once
#include <cstddef>
#include <cstdint>

namespace dd::cpu::attn {

// The keys/values one query tile attends to: n_blocks blocks of lk rows each (one block per kv
// group), concatenated. Row t of block g starts at k[g] + t*k_tok (v likewise).
// Plain data only: these types are shared by files built with different ISA flags, and an
// inline member function could be merged by the linker into code for the wrong CPU.
struct KvSource {
    const float* const* k;
    const float* const* v;
    int64_t n_blocks, lk;
    int64_t k_tok, v_tok;
};

// One query tile: `rows` query rows (at most the kernel's tile_rows) of one (batch, head).
struct Tile {
    const float* q;
    int64_t q_tok;
    int64_t rows;
    int64_t dim;
    float scale;
    KvSource kv;
    float* out;
    int64_t o_tok;
};

struct Kernel {
    int64_t tile_rows;                                    // query rows per tile
    bool dense_kv;                                        // wants strided K/V packed densely
    size_t (*scratch_bytes)(int64_t dim, int64_t keys);   // per-thread scratch, 64-byte aligned
    void (*run)(const Tile& t, void* scratch);            // must not throw
};

// Bytes of densely packed K/V the driver may hold at once (default 32 MiB); returns the old
// value. Tests shrink it to force several rounds of heads.
size_t set_pack_budget(size_t bytes);

Kernel kernel_scalar();
#if defined(DD_ARCH_X86)
Kernel kernel_avx2();
Kernel kernel_avx512();
#endif
#if defined(DD_ARCH_ARM64)
Kernel kernel_neon();
#endif

} // namespace dd::cpu::attn
