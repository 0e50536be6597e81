#include "out_folder.h"

#include <signal.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "pipeline/file_util.h"
#include "tensor/error.h"

namespace fs = std::filesystem;

namespace {

bool is_empty_dir(const std::string& p) {
    std::error_code ec;
    return fs::is_empty(p, ec) && !ec;
}

// The summary.json dd-run writes last: an object with the clip and its samples.
bool written_by_dd_run(const std::string& dir) {
    const std::string summary = dir + "/summary.json";
    if (!fs::is_regular_file(summary)) return false;
    try {
        const std::vector<uint8_t> bytes = dd::read_file_bytes(summary);
        const nlohmann::json j = nlohmann::json::parse(bytes.begin(), bytes.end());
        return j.is_object() && j.contains("clip") && j.contains("samples") && j["samples"].is_array();
    } catch (const std::exception&) {
        return false;
    }
}

// A folder dd-run filled with one sub-folder per clip (several clips, one --out).
bool holds_dd_run_outputs(const std::string& dir) {
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec))
        if (e.is_directory(ec) && written_by_dd_run(e.path().string())) return true;
    return false;
}

std::string parent_of(const std::string& p) {
    const fs::path parent = fs::path(p).parent_path();
    return parent.empty() ? "." : parent.string();
}

// Absolute, with links, "." and ".." resolved as the file system does (a link's ".." is the
// parent of its target), as far as the path exists.
std::string resolved(const std::string& p) {
    std::error_code ec;
    const fs::path r = fs::weakly_canonical(fs::absolute(p, ec), ec);
    return ec ? fs::path(p).lexically_normal().string() : r.string();
}

// Temporaries "<out>.partial-PID" of runs that were killed: exactly that name, a folder, its
// PID gone, and no summary.json (which dd-run writes last, so a finished output has one).
void remove_stale_partials(const std::string& out) {
    const fs::path dir = fs::path(out).parent_path();
    const std::string prefix = fs::path(out).filename().string() + ".partial-";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string name = e.path().filename().string();
        if (name.size() <= prefix.size() || name.compare(0, prefix.size(), prefix) != 0) continue;
        const std::string digits = name.substr(prefix.size());
        if (digits.size() > 9 || digits.find_first_not_of("0123456789") != std::string::npos) continue;
        const pid_t pid = pid_t(std::stol(digits));
        if (pid <= 0 || kill(pid, 0) == 0 || errno != ESRCH) continue;
        if (!e.is_directory(ec) || e.is_symlink(ec) || fs::exists(e.path() / "summary.json", ec)) continue;
        fs::remove_all(e.path(), ec);
    }
}

} // namespace

std::string resolve_out_folder(const std::string& out) {
    std::string r = resolved(out);
    while (r.size() > 1 && r.back() == '/') r.pop_back();
    if (r == "/") dd::fail("%s: --out cannot be the root folder", out.c_str());
    return r;
}

void check_out_folder(const std::string& out, const std::vector<std::string>& inputs) {
    for (const std::string& in : inputs) {
        if (in.empty()) continue;
        const std::string in_r = resolved(in);
        if (in_r == out || in_r.compare(0, out.size() + 1, out + "/") == 0)
            dd::fail("%s: the output folder holds %s, which this run reads; dd-run replaces its output folder "
                     "as a whole, so choose another --out",
                     out.c_str(), in.c_str());
    }
    struct stat st{};
    if (stat(out.c_str(), &st) == 0) {
        if (!S_ISDIR(st.st_mode))
            dd::fail("%s: exists and is not a folder; --out names the folder dd-run writes (and replaces)", out.c_str());
        if (!is_empty_dir(out) && !written_by_dd_run(out)) {
            if (holds_dd_run_outputs(out))
                dd::fail("%s: the folder holds the outputs of several clips, one sub-folder each; give one of those "
                         "sub-folders as --out, or a new or empty folder",
                         out.c_str());
            dd::fail("%s: the folder exists and holds files dd-run did not write (no dd-run summary.json); dd-run "
                     "replaces its output folder as a whole, so choose a new or empty folder, or remove this one",
                     out.c_str());
        }
    }
    // The first folder up the path that exists must be a folder we may write in.
    std::string up = parent_of(out);
    while (stat(up.c_str(), &st) != 0 && up != parent_of(up)) up = parent_of(up);
    if (!S_ISDIR(st.st_mode)) dd::fail("%s: cannot create the output folder: %s is not a folder", out.c_str(), up.c_str());
    if (access(up.c_str(), W_OK | X_OK) != 0)
        dd::fail("%s: cannot create the output folder: %s is not writable (%s)", out.c_str(), up.c_str(), std::strerror(errno));
}

void replace_out_folder(const std::string& out, const std::function<void(const std::string&)>& write) {
    const std::string partial = out + ".partial-" + std::to_string(getpid()), old = partial + ".old";
    remove_stale_partials(out);
    std::error_code ec;
    fs::remove_all(partial, ec);  // never follows links; these two carry this process's PID
    fs::remove_all(old, ec);
    try {
        write(partial);
        struct stat st{};
        const bool had = lstat(out.c_str(), &st) == 0;
        if (had && rename(out.c_str(), old.c_str()) != 0)
            dd::fail("%s: cannot replace the existing folder (%s)", out.c_str(), std::strerror(errno));
        if (rename(partial.c_str(), out.c_str()) != 0) {
            const int err = errno;
            if (had) rename(old.c_str(), out.c_str());  // put the old outputs back
            dd::fail("%s: cannot create the output folder (%s)", out.c_str(), std::strerror(err));
        }
        if (had) fs::remove_all(old, ec);
    } catch (...) {
        fs::remove_all(partial, ec);
        throw;
    }
}
