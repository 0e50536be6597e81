// Masked nearest resize against the upstream selections in roe-cases (mnr.*): the mask matches
// exactly, and every chosen pixel is one of the equidistant nearest admissible candidates
// (upstream breaks those ties by float32 rounding, we take the first in window order).
#include <doctest/doctest.h>

#include <algorithm>
#include <string>
#include <vector>

#include "pipeline/masked_resize.h"
#include "tensor/error.h"
#include "tensor/safetensors.h"
#include "test_util.h"

using namespace dd;

TEST_CASE("masked resize: upstream selections of roe-cases mnr.* (prompt and ROE sizes)") {
    auto in = SafetensorsFile::open(ddtest::data_dir() + "/roe-cases/inputs.safetensors");
    auto ex = SafetensorsFile::open(ddtest::data_dir() + "/roe-cases/expected.safetensors");
    const std::vector<float> depth = in->to_floats("mnr.depth");  // (1, 2, 1, 42, 70)
    const int H = 42, W = 70, maps = 2;
    REQUIRE(depth.size() == size_t(maps * H * W));

    const int sizes[][2] = {{21, 35}, {10, 17}, {5, 8}, {128, 128}};
    for (const auto& sz : sizes) {
        const int h = sz[0], w = sz[1];
        const std::string key = "mnr." + std::to_string(h) + "x" + std::to_string(w);
        CAPTURE(key);
        const std::vector<float> ref_d = ex->to_floats(key + ".depth"), ref_m = ex->to_floats(key + ".mask");
        const std::vector<float> ref_i = ex->to_floats(key + ".src_i"), ref_j = ex->to_floats(key + ".src_j");
        REQUIRE(ref_d.size() == size_t(maps * h * w));
        int n_valid = 0, n_tied = 0, n_other_choice = 0, bad_mask = 0, bad_choice = 0, bad_fallback = 0;
        for (int m = 0; m < maps; ++m) {
            const float* img = depth.data() + size_t(m) * H * W;
            std::vector<uint8_t> mask(size_t(H) * W);
            for (size_t k = 0; k < mask.size(); ++k) mask[k] = img[k] > 0;
            const MaskedResize r = masked_nearest_resize(mask.data(), H, W, h, w);
            std::vector<float> out(size_t(h) * w);
            r.gather(img, out.data());
            for (int i = 0; i < h; ++i)
                for (int j = 0; j < w; ++j) {
                    const size_t t = size_t(i) * w + j, rt = size_t(m) * h * w + t;
                    const int32_t ref_src = int32_t(ref_i[rt]) * W + int32_t(ref_j[rt]);
                    if (r.valid[t] != (ref_m[rt] != 0)) ++bad_mask;
                    if (!r.valid[t]) {
                        // Upstream's fallback is the window's first cell: same pixel, same value.
                        if (r.src[t] != ref_src || out[t] != ref_d[rt]) ++bad_fallback;
                        continue;
                    }
                    ++n_valid;
                    const std::vector<int32_t> ties = masked_nearest_ties(mask.data(), H, W, h, w, i, j);
                    const bool ref_is_tie = std::find(ties.begin(), ties.end(), ref_src) != ties.end();
                    if (ties.empty() || ties[0] != r.src[t] || !ref_is_tie || img[ref_src] != ref_d[rt]) ++bad_choice;
                    if (ties.size() > 1) ++n_tied;
                    if (r.src[t] != ref_src) ++n_other_choice;
                }
        }
        MESSAGE(key << ": " << n_valid << " valid, " << n_tied << " with equidistant candidates, " << n_other_choice
                    << " where upstream's rounding picked another of them");
        CHECK(bad_mask == 0);
        CHECK(bad_choice == 0);
        CHECK(bad_fallback == 0);
    }
}

TEST_CASE("masked resize: integer factor picks the first row-major of equidistant block pixels") {
    // All valid, factor 2: the four pixels of each 2x2 block are equidistant; the first wins.
    const int H = 8, W = 12;
    std::vector<uint8_t> all(size_t(H) * W, 1);
    const MaskedResize r = masked_nearest_resize(all.data(), H, W, H / 2, W / 2);
    for (int i = 0; i < H / 2; ++i)
        for (int j = 0; j < W / 2; ++j) {
            CHECK(r.valid[i * (W / 2) + j] == 1);
            CHECK(r.src[i * (W / 2) + j] == (2 * i) * W + 2 * j);
            CHECK(masked_nearest_ties(all.data(), H, W, H / 2, W / 2, i, j).size() == 4);
        }
    // Factor 4: the inner 2x2 of a block is nearest; with only a corner valid, the corner is chosen.
    std::vector<uint8_t> corner(size_t(H) * W, 0);
    corner[3 * W + 7] = 1;  // block (0, 1) holds rows 0..3, cols 4..7
    const MaskedResize q = masked_nearest_resize(corner.data(), H, W, H / 4, W / 4);
    CHECK(q.valid[1] == 1);
    CHECK(q.src[1] == 3 * W + 7);
    CHECK(q.valid[0] == 0);
    CHECK(q.src[0] == 0);  // fallback: the window's top-left cell
    CHECK(masked_nearest_ties(all.data(), H, W, H / 4, W / 4, 1, 2).size() == 4);
}

TEST_CASE("masked resize: empty mask, fallback cells and bad sizes") {
    const int H = 6, W = 10;
    std::vector<uint8_t> none(size_t(H) * W, 0);
    const MaskedResize r = masked_nearest_resize(none.data(), H, W, 3, 4);
    for (int i = 0; i < 3; ++i)
        for (int j = 0; j < 4; ++j) {
            CHECK(r.valid[i * 4 + j] == 0);
            // Window origin round_half_even(j·10/4) = 0, 2 (2.5), 5, 8 (7.5); rows 2·i.
            const int ox[] = {0, 2, 5, 8};
            CHECK(r.src[i * 4 + j] == (2 * i) * W + ox[j]);
        }
    CHECK(masked_nearest_ties(none.data(), H, W, 3, 4, 1, 1).empty());
    CHECK_THROWS_WITH(masked_nearest_resize(none.data(), H, W, 0, 4),
                      "masked nearest resize: sizes must be positive (source 6x10, target 0x4)");
    CHECK_THROWS_WITH(masked_nearest_ties(none.data(), H, W, 3, 4, 3, 0),
                      "masked nearest resize: target pixel (3, 0) is outside 3x4");
}
