#include "requantize.h"

#include <memory>

#include "model/hparams.h"
#include "model/weight_check.h"
#include "tensor/error.h"
#include "tensor/file_target.h"
#include "tensor/gguf.h"
#include "tensor/quant.h"
#include "tensor_stream.h"

namespace dd {

TypeSummary requantize_model(const RequantizeOptions& o) {
    if (o.in == o.out || same_file(o.in, o.out)) fail("%s: the output would overwrite the input", o.out.c_str());
    std::unique_ptr<GgufFile> in = GgufFile::open(o.in);
    check_model_tensors(*in, read_hparams(*in));  // refuses files that are not complete drivingdepth models

    GgufWriter w;
    for (const GgufKv& kv : in->kvs())
        if (kv.key != "drivingdepth.file_type") w.copy_kv(kv);
    w.set_str("drivingdepth.file_type", o.requested ? "mixed" : dtype_name(o.type));

    struct Item {
        const GgufTensor* t;
        std::vector<int64_t> ne;
        TypeChoice c;
    };
    std::vector<Item> items;
    uint64_t total = 0;
    for (const GgufTensor& t : in->tensors()) {
        Item it{&t, std::vector<int64_t>(t.ne, t.ne + t.n_dims), {}};
        it.c = choose_type(t.name, it.ne, o.requested ? o.requested(t.name) : o.type, o.keeps);
        if (it.c.type != t.type && dtype_traits(t.type).quantized)
            fail("%s: tensor '%s' is already %s; dd-quantize needs F32, F16 or BF16 tensors (quantizing twice "
                 "loses precision): convert from the checkpoint instead",
                 o.in.c_str(), t.name.c_str(), dtype_name(t.type));
        if (t.type == DType::I32 && it.c.type != DType::I32) it.c = {DType::I32, TypeReason::Keep};  // indices: copy
        total += tensor_bytes(it.c.type, it.ne);
        items.push_back(std::move(it));
    }

    TypeSummary summary;
    Progress progress(total, o.log == nullptr);
    for (const Item& it : items) {
        const GgufTensor& t = *it.t;
        if (it.c.type == t.type) {
            const GgufTensor* tp = &t;  // already the right type: copy the bytes
            w.add_tensor(t.name, t.type, t.n_dims, t.ne, [tp, &progress](const GgufWriter::Emit& emit) {
                emit(tp->data, tp->nbytes);
                progress.advance(tp->nbytes, tp->name);
            });
        } else {
            const DType src = t.type;
            const int64_t row = t.ne[0];
            const size_t row_bytes = dtype_row_bytes(src, row);
            const uint8_t* base = static_cast<const uint8_t*>(t.data);
            // stream_tensor asks for whole rows, so `first` is a row boundary
            FloatReader read = [=](int64_t first, int64_t n, float* out) {
                dequantize_row(src, base + size_t(first / row) * row_bytes, out, n);
            };
            w.add_tensor(t.name, it.c.type, t.n_dims, t.ne, stream_tensor(it.c.type, it.ne, read, &progress, t.name,
                                                                      o.in + ": tensor '" + t.name + "'"));
        }
        summary.add(it.c.type, it.c.reason, t.n_elements, tensor_bytes(it.c.type, it.ne));
    }
    w.write(o.out);
    progress.finish();
    return summary;
}

} // namespace dd
