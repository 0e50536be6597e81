#include "cam_enc.h"

#include <algorithm>
#include <cmath>

namespace dd {

// Rotation matrix → quaternion (r, i, j, k), pytorch3d's branch selection (model.md §4).
static void matrix_to_quaternion(const float m[3][3], float q[4]) {
    const float diag[4] = {1 + m[0][0] + m[1][1] + m[2][2], 1 + m[0][0] - m[1][1] - m[2][2],
                           1 - m[0][0] + m[1][1] - m[2][2], 1 - m[0][0] - m[1][1] + m[2][2]};
    float qa[4];
    for (int i = 0; i < 4; ++i) qa[i] = diag[i] > 0 ? std::sqrt(diag[i]) : 0.0f;
    const float cand[4][4] = {
        {qa[0] * qa[0], m[2][1] - m[1][2], m[0][2] - m[2][0], m[1][0] - m[0][1]},
        {m[2][1] - m[1][2], qa[1] * qa[1], m[1][0] + m[0][1], m[0][2] + m[2][0]},
        {m[0][2] - m[2][0], m[1][0] + m[0][1], qa[2] * qa[2], m[1][2] + m[2][1]},
        {m[1][0] - m[0][1], m[2][0] + m[0][2], m[2][1] + m[1][2], qa[3] * qa[3]},
    };
    const int c = int(std::max_element(qa, qa + 4) - qa);  // first maximum on ties
    const float den = 2.0f * std::max(qa[c], 0.1f);
    for (int i = 0; i < 4; ++i) q[i] = cand[c][i] / den;
}

std::vector<float> pose_encoding(const std::vector<float>& w2c, const std::vector<float>& K, int S, int H, int W) {
    std::vector<float> enc(size_t(S) * 9);
    for (int s = 0; s < S; ++s) {
        const float* E = &w2c[size_t(s) * 16];
        const float* k = &K[size_t(s) * 9];
        float R[3][3], t[3];
        for (int i = 0; i < 3; ++i) {  // c2w = [Rᵀ | −Rᵀ t]
            for (int j = 0; j < 3; ++j) R[i][j] = E[j * 4 + i];
            t[i] = -(R[i][0] * E[3] + R[i][1] * E[7] + R[i][2] * E[11]);
        }
        float q[4];
        matrix_to_quaternion(R, q);
        float* o = &enc[size_t(s) * 9];
        o[0] = t[0];
        o[1] = t[1];
        o[2] = t[2];
        const float sign = q[0] < 0 ? -1.0f : 1.0f;  // scalar part w >= 0
        o[3] = sign * q[1];
        o[4] = sign * q[2];
        o[5] = sign * q[3];
        o[6] = sign * q[0];
        o[7] = 2.0f * std::atan((float(H) / 2.0f) / k[4]);
        o[8] = 2.0f * std::atan((float(W) / 2.0f) / k[0]);
    }
    return enc;
}

Tensor* cam_enc_forward(const Module& m, const CamEncParams& p, Tensor* pose) {
    const int64_t D = p.dim_out, S = pose->ne[1], hd = D / p.heads;
    Tensor* x = linear(m["pose_branch"]["fc2"], gelu(linear(m["pose_branch"]["fc1"], pose)));
    x = layer_norm(m["token_norm"], x, 1e-5f);
    x = reshape(x, D, S, 1);  // one sequence: every image of the clip attends to every other
    for (int j = 0; j < p.trunk_depth; ++j) {
        const Module b = m["trunk"][j];
        Tensor* qkv = linear(b["attn"]["qkv"], layer_norm(b["norm1"], x, 1e-5f));
        Tensor* a = attention_core(split_heads(qkv, 0, p.heads, hd), split_heads(qkv, D, p.heads, hd),
                                   split_heads(qkv, 2 * D, p.heads, hd), AttnSettings{});
        x = add(x, layer_scale(b["ls1"], linear(b["attn"]["proj"], a)));
        x = add(x, layer_scale(b["ls2"], gelu_mlp(b["mlp"], layer_norm(b["norm2"], x, 1e-5f))));
    }
    return reshape(layer_norm(m["trunk_norm"], x, 1e-5f), D, S);
}

} // namespace dd
