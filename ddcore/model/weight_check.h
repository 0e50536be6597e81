// A GGUF file's tensors against its own hyper-parameters, checked once at load: every tensor
// the network will look up is there with the shape the hyper-parameters give, so a wrong or
// damaged file is refused by name before any clip runs (and not halfway through a forward).
#pragma once

namespace dd {

class GgufFile;
struct HParams;

// dd::Error naming the file, the first tensor that is missing or misshapen, and the
// hyper-parameters that call for it.
void check_model_tensors(const GgufFile& f, const HParams& hp);

} // namespace dd
