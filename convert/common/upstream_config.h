// Hyper-parameters from an upstream config.json:
//  * the fixtures' format: `effective_constructor_args` (the arguments each upstream module was
//    built with, sections named like "anyview.net (DinoV2)") plus `tiny_vit_factories` (the
//    three numbers the fixtures override in the vit_giant2 / vit_large factories);
//  * a Hugging Face config.json whose `model_name` is a preset (e.g. "da3nested-giant-large").
// Errors name the config file and the JSON field.
#pragma once
#include <string>

#include <nlohmann/json_fwd.hpp>

#include "model/hparams.h"

namespace dd {

struct ModelConfig {
    HParams hp;
    std::string name;  // for general.name: the fixture or model name
};

ModelConfig config_from_file(const std::string& path);
ModelConfig config_from_json(const nlohmann::json& j, const std::string& source);

} // namespace dd
