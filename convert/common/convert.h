// dd-convert's work: hyper-parameters (config or preset) + checkpoint(s) -> one GGUF file, or a
// full-size model of random values. Every tensor the hyper-parameters call for must be in the
// checkpoint with exactly the expected shape, and every checkpoint tensor must be one of them
// (official-only parts are skipped and counted); anything else is an error naming the file,
// the tensor and the hyper-parameter. Nothing is written unless all checks pass, and the output
// appears only when complete (GgufWriter writes OUT.tmp, then renames).
#pragma once
#include <cstdint>
#include <cstdio>
#include <string>
#include <vector>

#include "model/hparams.h"
#include "random_weights.h"
#include "tensor/dtype.h"
#include "type_rules.h"
#include "type_summary.h"

namespace dd {

constexpr const char* kConverterVersion = "dd-convert 0.1.0";

struct ConvertOptions {
    std::string input;                // main checkpoint (.safetensors); unused with `random`
    std::vector<std::string> merges;  // later files win on shared keys
    std::string config;               // upstream config.json (default: config.json next to input)
    std::string preset;               // or a built-in preset (presets.h)
    std::string out;
    DType type = DType::F32;
    std::vector<KeepRule> keeps;
    bool random = false;              // full-size model of random values (needs config or preset)
    uint64_t seed = kDefaultRandomSeed;
    bool allow_unexpected = false;    // skip (and list) tensors the model does not have, instead of failing
    bool dry_run = false;             // check and plan only: the report's summary, no file
    FILE* log = stderr;               // notes, progress; nullptr: silent
};

struct ConvertReport {
    HParams hp;
    std::string name;                 // general.name
    size_t tensors = 0;               // written
    size_t skipped_official = 0;      // gs_head / DualDPT aux tensors left out
    size_t skipped_unexpected = 0;    // with allow_unexpected
    std::vector<size_t> supplied;     // per input file: tensors taken from it
    std::vector<std::string> notes;   // parts dropped or kept automatically, merges
    TypeSummary summary;
};

ConvertReport convert_model(const ConvertOptions& opt);

} // namespace dd
