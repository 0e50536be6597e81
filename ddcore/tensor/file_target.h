// Which file a write replaces, and whether two paths name one file: the checks every writer
// (GGUF, images, summaries) makes before it renames a finished temporary into place.
#pragma once
#include <string>

namespace dd {

// The file a write to `path` replaces: a symbolic link's target (the link stays a link), else
// `path` itself. dd::Error when something other than a regular file is there (a directory, a
// device, a pipe) or the link leads nowhere: renaming onto those would destroy them.
std::string replacement_target(const std::string& path);

// Both paths exist and are the same file (through links, "./" spellings, hard links).
bool same_file(const std::string& a, const std::string& b);

} // namespace dd
