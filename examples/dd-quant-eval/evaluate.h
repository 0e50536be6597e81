// Runs one variant end to end: quantize the F32 model into a temporary GGUF (under $TMPDIR,
// removed afterwards), run the clip on it, measure, and compare with the reference run.
#pragma once
#include <string>

#include "compare.h"
#include "model/hparams.h"
#include "pipeline/clip.h"
#include "pipeline/runner.h"
#include "variants.h"

namespace ddqe {

struct EvalRow {
    Variant variant;
    ModelSize size;
    uint64_t file_bytes = 0;
    uint64_t activation_peak = 0;   // the planner's peak of the run's activations
    double seconds = 0;             // wall time of the run (network + post-processing)
    bool has_error = false;         // false for the reference row
    OutputError error;
    uint64_t peak_bytes() const { return size.bytes + activation_peak; }
};

struct EvalContext {
    std::string model_path;         // the F32 (F16/BF16) input
    const dd::HParams* hp = nullptr;
    const dd::ClipData* clip = nullptr;
    dd::RunOptions run;
};

// Runs `model` (already open) and fills the measured columns of `row`.
dd::RunResult timed_run(const dd::GgufFile& model, const EvalContext& ctx, EvalRow* row);

// Quantizes, runs and compares one variant.
EvalRow evaluate(const Variant& v, const EvalContext& ctx, const Reference& ref);

} // namespace ddqe
