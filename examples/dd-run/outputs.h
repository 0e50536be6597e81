// Everything dd-run writes for one clip, into a fresh directory that replaces OUT only when
// complete: per-view maps, point clouds, summary.json.
#pragma once
#include <string>

#include <nlohmann/json.hpp>

#include "dd.h"
#include "pipeline/clip.h"
#include "pipeline/clip_json.h"

struct RunContext {
    std::string model_path;
    dd_model_info model;
    std::string backend;
    int threads = 0;
    const dd::RawClip* raw = nullptr;
    const dd::ClipJsonInfo* info = nullptr;
};

// Writes the outputs of `result` and returns summary.json's content.
nlohmann::json write_clip_outputs(const std::string& out_dir, const dd_result* result, const RunContext& ctx);
