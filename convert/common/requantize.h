// dd-quantize's work: an F32 / F16 / BF16 drivingdepth GGUF -> the same model in another output
// type, by the type rules of type_rules.h, without the source checkpoint. Metadata is copied
// unchanged (drivingdepth.file_type is updated); tensors stream through, one chunk at a time.
#pragma once
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "tensor/dtype.h"
#include "type_rules.h"
#include "type_summary.h"

namespace dd {

struct RequantizeOptions {
    std::string in, out;
    DType type = DType::Q8_0;
    std::vector<KeepRule> keeps;
    // Per-tensor requested type in place of `type` (dd-quant-eval's recipes): the type rules
    // still apply to it (1-D, embeddings and tiny tensors stay f32; rows that do not fit fall
    // back). drivingdepth.file_type is then "mixed".
    std::function<DType(const std::string& name)> requested;
    FILE* log = stderr;  // progress; nullptr: silent
};

TypeSummary requantize_model(const RequantizeOptions& opt);

} // namespace dd
