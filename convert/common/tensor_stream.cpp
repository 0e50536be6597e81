#include "tensor_stream.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

#include "tensor/error.h"
#include "type_summary.h"
#include "tensor/quant.h"

namespace dd {

namespace {
constexpr int64_t kChunkElements = int64_t(1) << 20;  // 4 MB of floats per chunk
constexpr uint64_t kQuietBelowBytes = 64u << 20;       // small models finish before progress helps
}

void Progress::advance(uint64_t bytes, const std::string& tensor) {
    done_ += bytes;
    if (quiet_ || total_ < kQuietBelowBytes) return;
    // A terminal gets one line redrawn every 1%; a log file a new line every 10%.
    const bool tty = isatty(fileno(stderr));
    const int step = tty ? 1 : 10;
    const int pct = int(done_ * 100 / total_);
    if (pct / step == last_pct_ / step) return;
    last_pct_ = pct;
    std::fprintf(stderr, tty ? "\r[%3d%%] %s / %s  %-60.60s" : "[%3d%%] %s / %s  %s\n", pct,
                 human_bytes(done_).c_str(), human_bytes(total_).c_str(), tensor.c_str());
    std::fflush(stderr);
}

void Progress::finish() {
    if (!quiet_ && last_pct_ >= 0 && isatty(fileno(stderr))) std::fprintf(stderr, "\n");
}

uint64_t tensor_bytes(DType type, const std::vector<int64_t>& ne) {
    uint64_t rows = 1;
    for (size_t d = 1; d < ne.size(); d++) rows *= uint64_t(ne[d]);
    return rows * dtype_row_bytes(type, ne[0]);
}

GgufWriter::Producer stream_tensor(DType type, const std::vector<int64_t>& ne, FloatReader read,
                                   Progress* progress, const std::string& name, const std::string& source) {
    return [type, ne, read, progress, name, source](const GgufWriter::Emit& emit) {
        const int64_t row = ne[0];
        int64_t rows = 1;
        for (size_t d = 1; d < ne.size(); d++) rows *= ne[d];
        const size_t row_bytes = dtype_row_bytes(type, row);
        const int64_t chunk_rows = std::max<int64_t>(1, kChunkElements / row);
        std::vector<float> x(size_t(std::min(rows, chunk_rows) * row));
        std::vector<uint8_t> y(size_t(std::min(rows, chunk_rows)) * row_bytes);
        for (int64_t r0 = 0; r0 < rows; r0 += chunk_rows) {
            const int64_t nr = std::min(chunk_rows, rows - r0);
            read(r0 * row, nr * row, x.data());
            const auto bad = std::find_if(x.begin(), x.begin() + nr * row, [](float v) { return !std::isfinite(v); });
            if (bad != x.begin() + nr * row)
                fail("%s: element %lld is %g; a weight must be a finite number (the file is damaged)", source.c_str(),
                     (long long)(r0 * row + (bad - x.begin())), double(*bad));
#pragma omp parallel for schedule(static) if (nr * row >= 65536)
            for (int64_t r = 0; r < nr; r++)
                quantize_row(type, x.data() + r * row, y.data() + size_t(r) * row_bytes, row);
            emit(y.data(), size_t(nr) * row_bytes);
            if (progress) progress->advance(uint64_t(nr) * row_bytes, name);
        }
    };
}

} // namespace dd
