// 3x3 stride-1 convolutions by Winograd's minimal filtering F(2x2, 3x3) (Lavin & Gray, "Fast
// Algorithms for Convolutional Neural Networks", 2016): each 2x2 block of outputs ("tile")
// comes from the 4x4 input patch around it with 16 multiplies per input/output channel pair
// instead of 36. The convolution becomes 16 GEMMs of depth cin, one per transformed position
// p, in place of one of depth 9 cin:
//   U_p = (G g G^T)_p   the weights, cout x cin, transformed once per call, packed as A panels;
//   V_p = (B^T d B)_p   the input patches, cin x tiles, in the micro-kernel's strip layout;
//   out = A^T M A       with M_p = U_p V_p, plus the bias and the epilogue.
// The transform matrices hold only 0, +-1 and 1/2, so they add a few roundings per output.
// Work items are blocks of consecutive tiles (over the whole batch); each thread transforms its
// block's input once, then runs the 16 products and the output transform channel group by
// channel group, so V stays in L2 and the products in a small buffer.
#include <omp.h>

#include <algorithm>
#include <cstring>

#include "../env_choice.h"
#include "../quant.h"
#include "conv_impl.h"
#include "dequant_k.h"

namespace dd::cpu {

namespace {
// DD_CONV=gemm or DD_CONV=winograd forces the path for every eligible convolution (to compare
// the two, or to run a whole model through one of them).
ConvPath g_conv_path = env_choice<ConvPath>("DD_CONV", {"gemm", "winograd"});
}

void set_conv_path(ConvPath p) { g_conv_path = p; }
ConvPath conv_path() { return g_conv_path; }

namespace conv {
namespace {

constexpr int kPos = 16;                      // transformed positions of a 4x4 patch
constexpr int64_t kInputFloats = 1 << 17;     // aim for V of one block (16 x cin x tiles) <= 512 KB
constexpr int64_t kMaxStrips = 8;             // tiles per block <= 8 strips of nr
constexpr int64_t kGroupRows = 64;            // output channels per product pass (whole panels)

struct Tiling {
    const Conv2dShape& s;
    int64_t oh, ow, th, tw, per_image, total;
    explicit Tiling(const Conv2dShape& shape)
        : s(shape), oh(shape.out_h()), ow(shape.out_w()), th((oh + 1) / 2), tw((ow + 1) / 2),
          per_image(th * tw), total(shape.batch * th * tw) {}
};

// Where the packed U_p panel of rows starting at `start` (height h) for the k block at k0 lives.
struct PackedWeights {
    float* base;
    int64_t cout, cin, kc;
    float* panel(int p, int64_t k0, int64_t start) const {
        const int64_t kcb = std::min(kc, cin - k0);
        return base + size_t(p) * size_t(cout * cin) + size_t(k0 * cout + start * kcb);
    }
};

// G g G^T of one 3x3 kernel g (row-major), G = [1 0 0; .5 .5 .5; .5 -.5 .5; 0 0 1].
void transform_kernel(const float* g, float u[kPos]) {
    float t[4][3];
    for (int c = 0; c < 3; ++c) {
        t[0][c] = g[c];
        t[1][c] = 0.5f * (g[c] + g[3 + c] + g[6 + c]);
        t[2][c] = 0.5f * (g[c] - g[3 + c] + g[6 + c]);
        t[3][c] = g[6 + c];
    }
    for (int r = 0; r < 4; ++r) {
        u[r * 4 + 0] = t[r][0];
        u[r * 4 + 1] = 0.5f * (t[r][0] + t[r][1] + t[r][2]);
        u[r * 4 + 2] = 0.5f * (t[r][0] - t[r][1] + t[r][2]);
        u[r * 4 + 3] = t[r][2];
    }
}

// All U_p, packed panel by panel as pack_block lays out an A block (see PackedWeights).
void transform_weights(const Conv2dShape& s, const void* w, DType wtype, const gemm::Kernel& kern,
                       int nth, const PackedWeights& u, float* rows) {
    const gemm::RowPanels panels(s.cout, kern.mr);
    const int64_t k9 = s.cin * 9;
    const size_t row_bytes = dtype_row_bytes(wtype, k9);
#pragma omp parallel for schedule(dynamic, 1) num_threads(nth) if (nth > 1)
    for (int64_t q = 0; q < panels.count; ++q) {
        float* own = rows + size_t(omp_get_thread_num()) * size_t(k9);
        const int64_t start = panels.start(q);
        const int h = panels.height(q);
        for (int r = 0; r < h; ++r) {
            const auto* src = static_cast<const unsigned char*>(w) + size_t(start + r) * row_bytes;
            const float* g = reinterpret_cast<const float*>(src);
            if (wtype != DType::F32) {
                dequantize_row_simd(wtype, src, own, k9);
                g = own;
            }
            for (int64_t ci = 0; ci < s.cin; ++ci) {
                float v[kPos];
                transform_kernel(g + ci * 9, v);
                const int64_t k0 = ci / u.kc * u.kc;
                for (int p = 0; p < kPos; ++p) u.panel(p, k0, start)[(ci - k0) * h + r] = v[p];
            }
        }
    }
}

constexpr int kMaxNr = 64;  // widest strip of any micro-kernel

// B^T = [1 0 -1 0; 0 1 1 0; 0 -1 1 0; 0 1 0 -1] applied to a 4x4 patch d (both sides), for n
// patches at once: d[y][x][j] -> v[p][j] (p = 4 y + x); d is overwritten with B^T d. Loops
// over j, so they vectorise.
void input_kernel(float (*d)[4][kMaxNr], int n, float* const* v) {
    for (int x = 0; x < 4; ++x) {
        float e[4][kMaxNr];
        for (int j = 0; j < n; ++j) {
            e[0][j] = d[0][x][j] - d[2][x][j];
            e[1][j] = d[1][x][j] + d[2][x][j];
            e[2][j] = d[2][x][j] - d[1][x][j];
            e[3][j] = d[1][x][j] - d[3][x][j];
        }
        for (int y = 0; y < 4; ++y) std::memcpy(d[y][x], e[y], sizeof(float) * size_t(n));
    }
    for (int y = 0; y < 4; ++y) {
        const float *d0 = d[y][0], *d1 = d[y][1], *d2 = d[y][2], *d3 = d[y][3];
        float *v0 = v[y * 4], *v1 = v[y * 4 + 1], *v2 = v[y * 4 + 2], *v3 = v[y * 4 + 3];
        for (int j = 0; j < n; ++j) {
            v0[j] = d0[j] - d2[j];
            v1[j] = d1[j] + d2[j];
            v2[j] = d2[j] - d1[j];
            v3[j] = d1[j] - d3[j];
        }
    }
}

// B^T d B of the 4x4 patches of tiles [t0, t0 + nb) (zeros past the last tile), all channels:
// position p, channel ci, tile j at v[((p * strips + j / nr) * cin + ci) * nr + j % nr].
// A strip whose nr patches lie in one tile row, inside the image, reads each input row once
// (split into even and odd columns); other strips gather patch by patch, with zero padding.
void transform_input(const Tiling& tl, const float* in, int64_t t0, int64_t nb, int nr, float* v) {
    const Conv2dShape& s = tl.s;
    const int64_t strips = nb / nr, plane = s.h * s.w;
    const size_t pos_floats = size_t(strips * s.cin * nr);
    for (int64_t st = 0; st < strips; ++st) {
        int64_t n[kMaxNr], iy0[kMaxNr], ix0[kMaxNr];
        bool real[kMaxNr];
        for (int j = 0; j < nr; ++j) {
            const int64_t t = t0 + st * nr + j, tc = std::min(t, tl.total - 1);
            n[j] = tc / tl.per_image;
            const int64_t r = tc % tl.per_image;
            iy0[j] = 2 * (r / tl.tw) - s.pad_h;
            ix0[j] = 2 * (r % tl.tw) - s.pad_w;
            real[j] = t < tl.total;
        }
        const bool one_row = real[nr - 1] && n[0] == n[nr - 1] && iy0[0] == iy0[nr - 1];
        const bool inside = one_row && iy0[0] >= 0 && iy0[0] + 4 <= s.h && ix0[0] >= 0 && ix0[nr - 1] + 4 <= s.w;
        alignas(64) float d[4][4][kMaxNr];
        float* dst[kPos];
        for (int64_t ci = 0; ci < s.cin; ++ci) {
            for (int p = 0; p < kPos; ++p) dst[p] = v + size_t(p) * pos_floats + size_t((st * s.cin + ci) * nr);
            if (inside) {
                const float* base = in + (n[0] * s.cin + ci) * plane + iy0[0] * s.w + ix0[0];
                for (int y = 0; y < 4; ++y) {
                    const float* row = base + y * s.w;
                    float even[kMaxNr + 1], odd[kMaxNr + 1];
                    for (int k = 0; k <= nr; ++k) {
                        even[k] = row[2 * k];
                        odd[k] = row[2 * k + 1];
                    }
                    for (int j = 0; j < nr; ++j) {
                        d[y][0][j] = even[j];
                        d[y][1][j] = odd[j];
                        d[y][2][j] = even[j + 1];
                        d[y][3][j] = odd[j + 1];
                    }
                }
            } else {
                for (int j = 0; j < nr; ++j) {
                    const float* image = in + (n[j] * s.cin + ci) * plane;
                    for (int y = 0; y < 4; ++y)
                        for (int x = 0; x < 4; ++x) {
                            const int64_t iy = iy0[j] + y, ix = ix0[j] + x;
                            const bool ok = real[j] && iy >= 0 && iy < s.h && ix >= 0 && ix < s.w;
                            d[y][x][j] = ok ? image[iy * s.w + ix] : 0.0f;
                        }
                }
            }
            input_kernel(d, nr, dst);
        }
    }
}

// A^T M A for output channels [c0, c0 + rows) and tiles [t0, t0 + nb): M_p of channel c0 + r,
// tile j at m[(p * rows + r) * nb + j]. Adds the bias, writes the pixels that exist, and runs
// the epilogue on each run of them that is contiguous in memory (the tiles of one tile row).
void transform_output(const Tiling& tl, const float* m, int64_t rows, int64_t c0, int64_t t0,
                      int64_t nb, const float* bias, float* out, const Epilogue* epi) {
    const Conv2dShape& s = tl.s;
    const int64_t tiles = std::min(nb, tl.total - t0);
    const size_t pos_floats = size_t(rows * nb);
    constexpr int64_t kChunk = 64;
    for (int64_t r = 0; r < rows; ++r) {
        const int64_t co = c0 + r;
        const float b = bias ? bias[co] : 0.0f;
        for (int64_t j0 = 0; j0 < tiles; j0 += kChunk) {
            const int64_t len = std::min(kChunk, tiles - j0);
            const float* q[kPos];
            for (int p = 0; p < kPos; ++p) q[p] = m + size_t(p) * pos_floats + size_t(r * nb + j0);
            // A^T = [1 1 1 0; 0 1 -1 -1] on both sides; o[dy][dx] is the output at (2ty + dy, 2tx + dx).
            float o[2][2][kChunk];
            for (int64_t j = 0; j < len; ++j) {
                float e[2][4];
                for (int x = 0; x < 4; ++x) {
                    e[0][x] = q[x][j] + q[4 + x][j] + q[8 + x][j];
                    e[1][x] = q[4 + x][j] - q[8 + x][j] - q[12 + x][j];
                }
                for (int dy = 0; dy < 2; ++dy) {
                    o[dy][0][j] = b + e[dy][0] + e[dy][1] + e[dy][2];
                    o[dy][1][j] = b + e[dy][1] - e[dy][2] - e[dy][3];
                }
            }
            // Scatter, one run of tiles in the same tile row at a time.
            for (int64_t j = 0, end; j < len; j = end) {
                const int64_t t = t0 + j0 + j, n = t / tl.per_image, k = t % tl.per_image;
                const int64_t ty = k / tl.tw, tx = k % tl.tw;
                end = std::min(len, j + (tl.tw - tx));
                const int64_t x0 = 2 * tx, x1 = std::min(tl.ow, 2 * (tx + end - j));
                for (int64_t dy = 0; dy < 2 && 2 * ty + dy < tl.oh; ++dy) {
                    float* row = out + ((n * s.cout + co) * tl.oh + 2 * ty + dy) * tl.ow + x0;
                    for (int64_t x = 0; x < x1 - x0; ++x) row[x] = o[dy][x & 1][j + (x >> 1)];
                    if (epi) epi->apply(row, x1 - x0);
                }
            }
        }
    }
}

} // namespace

bool winograd_applies(const Conv2dShape& s) {
    if (s.kh != 3 || s.kw != 3 || s.stride_h != 1 || s.stride_w != 1) return false;
    switch (g_conv_path) {
    case ConvPath::Winograd: return true;
    case ConvPath::Gemm: return false;
    default:
        // Enough channels that the 16 products, not the transforms, take the time.
        return s.cin >= kWinogradMinCin && s.cout >= kWinogradMinCout;
    }
}

void conv_winograd(const Conv2dShape& s, const float* in, const void* w, DType wtype,
                   const float* bias, float* out, const gemm::Kernel& kern, int nth,
                   const Epilogue* epi) {
    const Tiling tl(s);
    const int nr = kern.nr;
    const int64_t strips = std::clamp<int64_t>(kInputFloats / (kPos * s.cin * nr), 1, kMaxStrips);
    const int64_t nb = strips * nr;
    const gemm::RowPanels panels(s.cout, kern.mr);
    const int64_t group_panels = std::max<int64_t>(1, kGroupRows / kern.mr);
    const int64_t groups = (panels.count + group_panels - 1) / group_panels;
    const int64_t group_rows_max = group_panels * (panels.base + 1);
    const int64_t blocks = (tl.total + nb - 1) / nb;
    // Few blocks (small images): split the channel groups over the threads too, each item then
    // transforming its block's input for itself.
    const int64_t splits = blocks >= 4 * nth ? 1 : groups;
    const int64_t items = blocks * splits;

    const size_t u_floats = size_t(kPos) * size_t(s.cout * s.cin);
    const size_t v_floats = size_t(kPos) * size_t(s.cin * nb);
    const size_t m_floats = size_t(kPos) * size_t(group_rows_max * nb);
    const PackedWeights u{gemm::thread_buffer(gemm::Slot::Prepack, u_floats), s.cout, s.cin, kern.kc};
    float* const rows = gemm::thread_buffer(gemm::Slot::PrepackScratch, size_t(nth) * size_t(s.cin * 9));
    float* const vbuf = gemm::thread_buffer(gemm::Slot::WinogradInput, size_t(nth) * v_floats);
    float* const mbuf = gemm::thread_buffer(gemm::Slot::WinogradProducts, size_t(nth) * m_floats);
    transform_weights(s, w, wtype, kern, nth, u, rows);

#pragma omp parallel num_threads(nth) if (nth > 1)
    {
        const int tid = omp_get_thread_num();
        float* const v = vbuf + size_t(tid) * v_floats;
        float* const m = mbuf + size_t(tid) * m_floats;
        int64_t have_block = -1;
#pragma omp for schedule(dynamic, 1)
        for (int64_t item = 0; item < items; ++item) {
            const int64_t block = item / splits, t0 = block * nb;
            if (block != have_block) transform_input(tl, in, t0, nb, nr, v);
            have_block = block;
            const int64_t g0 = splits == 1 ? 0 : item % splits, g1 = splits == 1 ? groups : g0 + 1;
            for (int64_t g = g0; g < g1; ++g) {
                const int64_t q0 = g * group_panels, q1 = std::min(panels.count, q0 + group_panels);
                const int64_t c0 = panels.start(q0), crows = panels.start(q1 - 1) + panels.height(q1 - 1) - c0;
                for (int p = 0; p < kPos; ++p)
                    for (int64_t k0 = 0; k0 < s.cin; k0 += kern.kc) {
                        gemm::TileArgs t;
                        t.kc = std::min(kern.kc, s.cin - k0);
                        t.accumulate = k0 > 0;
                        t.ldc = nb;
                        for (int64_t q = q0; q < q1; ++q) {
                            t.a = u.panel(p, k0, panels.start(q));
                            t.rows = panels.height(q);
                            for (int64_t st = 0; st < strips; ++st) {
                                t.b = v + size_t(((p * strips + st) * s.cin + k0) * nr);
                                t.c = m + size_t((p * crows + panels.start(q) - c0) * nb + st * nr);
                                kern.tile(t);
                            }
                        }
                    }
                transform_output(tl, m, crows, c0, t0, nb, bias, out, epi);
            }
        }
    }
}

} // namespace conv
} // namespace dd::cpu
