// Streams one tensor into a GgufWriter: reads floats a chunk of whole rows at a time, converts
// them to the output type (rows in parallel) and emits the bytes, so no model-sized buffer is
// ever held. Progress is reported per chunk.
#pragma once
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "layout.h"
#include "tensor/dtype.h"
#include "tensor/gguf.h"

namespace dd {

// Prints "[ 42%] 3.01 GB / 7.18 GB  <tensor>" to stderr for outputs of 64 MB and more.
class Progress {
public:
    Progress(uint64_t total_bytes, bool quiet) : total_(total_bytes), quiet_(quiet) {}
    void advance(uint64_t bytes, const std::string& tensor);
    void finish();

private:
    uint64_t total_, done_ = 0;
    int last_pct_ = -1;
    bool quiet_;
};

// A producer writing `ne` (GGUF order) elements read from `read`, converted to `type`. A NaN
// or infinite value is refused, naming `source` (file and tensor as the user knows them):
// no trained weight is one, and it would reach every output.
GgufWriter::Producer stream_tensor(DType type, const std::vector<int64_t>& ne, FloatReader read,
                                   Progress* progress, const std::string& name, const std::string& source);

// Bytes a tensor of `type` and dimensions `ne` occupies.
uint64_t tensor_bytes(DType type, const std::vector<int64_t>& ne);

} // namespace dd
