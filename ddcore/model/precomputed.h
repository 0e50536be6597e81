// Tables that depend only on the weights and the input resolution, computed once when a model
// is loaded instead of in every run: the positional embeddings resampled to the patch grid.
#pragma once
#include <map>
#include <string>
#include <vector>

#include "hparams.h"

namespace dd {

class GgufFile;

struct PrecomputedTables {
    std::map<std::string, std::vector<float>> values;  // by name, see pos_embed_table_name
};

// "anyview.pos_embed@20x36": the (D, 1 + ph·pw) table of interpolated_pos_embed (vit.h).
std::string pos_embed_table_name(const std::string& prefix, int ph, int pw);

// Both backbones' positional embeddings at the model's input resolution (hp.pre).
PrecomputedTables precompute_tables(const GgufFile& f, const HParams& hp);

} // namespace dd
