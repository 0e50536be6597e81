// Whole-file reads and path helpers shared by the pipeline's readers.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

namespace dd {

// The file's bytes; dd::Error "<what>: cannot open "<path>": <reason>" when it cannot be read.
// `what` prefixes the message (e.g. "clip.json: frames[0].lidar.points"); empty: the path alone.
std::vector<uint8_t> read_file_bytes(const std::string& path, const std::string& what = "");

// `rel` resolved against the directory of `base_file` (absolute `rel` stays as is).
std::string resolve_relative(const std::string& base_file, const std::string& rel);

} // namespace dd
