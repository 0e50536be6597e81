#include "layout.h"

#include <memory>

#include "tensor/error.h"
#include "tensor/safetensors.h"

namespace dd {

std::vector<float> transpose_conv_t(const float* w, int64_t cin, int64_t cout, int64_t k) {
    std::vector<float> r(size_t(cin * cout * k * k));
    for (int64_t ci = 0; ci < cin; ci++)
        for (int64_t co = 0; co < cout; co++)
            for (int64_t a = 0; a < k; a++)
                for (int64_t b = 0; b < k; b++)
                    r[size_t(((co * k + a) * k + b) * cin + ci)] = w[((ci * cout + co) * k + a) * k + b];
    return r;
}

FloatReader source_reader(TensorKind kind, const SafetensorsTensor& t) {
    if (kind != TensorKind::ConvTranspose)
        return [&t](int64_t first, int64_t n, float* out) { SafetensorsFile::read_floats(t, first, n, out); };
    // Transposed kernels are small (at most a few MB): reorder the whole tensor once, lazily.
    auto cache = std::make_shared<std::vector<float>>();
    return [&t, cache](int64_t first, int64_t n, float* out) {
        if (cache->empty()) {
            std::vector<float> w = SafetensorsFile::to_floats(t);
            *cache = transpose_conv_t(w.data(), t.shape[0], t.shape[1], t.shape[2]);
        }
        std::copy(cache->begin() + first, cache->begin() + first + n, out);
    };
}

} // namespace dd
