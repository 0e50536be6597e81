// dd-run's output folders. A clip's outputs are written to a fresh folder beside OUT that
// replaces OUT only when complete, so OUT is replaced wholesale: it must be new, empty or an
// earlier dd-run output, and must not hold any file the run reads.
#pragma once
#include <functional>
#include <string>
#include <vector>

// The folder `--out` names, as one absolute path with every link resolved ("res/", "./res",
// "link/../res" and a link to a folder all become the folder written): every check and the
// replacement use this one path. dd::Error for "/".
std::string resolve_out_folder(const std::string& out);

// dd::Error when the folder at `out` (resolved) cannot or must not be replaced: it is not a
// folder, holds one of `inputs`, is a folder dd-run did not write, or its parent cannot be
// written. Run before the work, and again just before the replacement.
void check_out_folder(const std::string& out, const std::vector<std::string>& inputs);

// Runs `write(folder)` on a temporary folder beside `out` (resolved), then puts that folder in
// the place of `out`; the old one is deleted only once the new one is there. If anything
// throws, nothing of the new one is left and `out` is as it was.
void replace_out_folder(const std::string& out, const std::function<void(const std::string&)>& write);
