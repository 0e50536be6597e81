// dd-run's output folders. A clip's outputs are written to a fresh folder beside OUT that
// replaces OUT only when complete, so OUT is replaced wholesale: it must be new, empty or an
// earlier dd-run output, and must not hold any file the run reads.
#pragma once
#include <functional>
#include <string>
#include <vector>

// dd::Error, before any work, when `out` cannot or must not be replaced: it is not a folder,
// holds one of `inputs`, is a folder dd-run did not write, or its parent cannot be written.
void check_out_folder(const std::string& out, const std::vector<std::string>& inputs);

// Runs `write(folder)` on a temporary folder beside `out`, then puts that folder in the place
// of `out`. If anything throws, nothing of it is left and `out` is as it was.
void replace_out_folder(const std::string& out, const std::function<void(const std::string&)>& write);

// The same path by another spelling ("a/../b", "./a", links): for comparing output folders.
std::string normalized_path(const std::string& p);
