#pragma once
#include <string>
#include <vector>

// `dd-bench model MODEL.gguf`: the whole network on a random clip, time per stage.
int bench_model(const std::vector<std::string>& args);
