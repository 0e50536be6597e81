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

std::string parent_of(const std::string& p) {
    const fs::path parent = fs::path(p).parent_path();
    return parent.empty() ? "." : parent.string();
}

} // namespace

std::string normalized_path(const std::string& p) {
    std::error_code ec;
    const fs::path n = fs::weakly_canonical(fs::absolute(p, ec), ec);
    return ec ? fs::path(p).lexically_normal().string() : n.string();
}

void check_out_folder(const std::string& out, const std::vector<std::string>& inputs) {
    const std::string out_n = normalized_path(out);
    for (const std::string& in : inputs) {
        if (in.empty()) continue;
        const std::string in_n = normalized_path(in);
        if (in_n == out_n || in_n.compare(0, out_n.size() + 1, out_n + "/") == 0)
            dd::fail("%s: the output folder holds %s, which this run reads; dd-run replaces its output folder "
                     "as a whole, so choose another --out",
                     out.c_str(), in.c_str());
    }
    struct stat st{};
    if (stat(out.c_str(), &st) == 0) {
        if (!S_ISDIR(st.st_mode))
            dd::fail("%s: exists and is not a folder; --out names the folder dd-run writes (and replaces)", out.c_str());
        if (!is_empty_dir(out) && !written_by_dd_run(out))
            dd::fail("%s: the folder exists and holds files dd-run did not write (no dd-run summary.json); dd-run "
                     "replaces its output folder as a whole, so choose a new or empty folder, or remove this one",
                     out.c_str());
    }
    // The first folder up the path that exists must be a folder we may write in.
    std::string up = parent_of(out_n);
    while (stat(up.c_str(), &st) != 0 && up != parent_of(up)) up = parent_of(up);
    if (!S_ISDIR(st.st_mode)) dd::fail("%s: cannot create the output folder: %s is not a folder", out.c_str(), up.c_str());
    if (access(up.c_str(), W_OK | X_OK) != 0)
        dd::fail("%s: cannot create the output folder: %s is not writable (%s)", out.c_str(), up.c_str(), std::strerror(errno));
}

namespace {

// Temporaries "<out>.partial-PID[.old]" of runs that were killed (their PID is gone).
void remove_stale_partials(const std::string& out) {
    const fs::path dir = fs::path(out).parent_path().empty() ? "." : fs::path(out).parent_path();
    const std::string prefix = fs::path(out).filename().string() + ".partial-";
    std::error_code ec;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        const std::string name = e.path().filename().string();
        if (name.compare(0, prefix.size(), prefix) != 0) continue;
        const long pid = std::strtol(name.c_str() + prefix.size(), nullptr, 10);
        if (pid > 0 && kill(pid_t(pid), 0) != 0 && errno == ESRCH) fs::remove_all(e.path(), ec);
    }
}

} // namespace

void replace_out_folder(const std::string& out_given, const std::function<void(const std::string&)>& write) {
    // "res/" must not put the temporary inside res/: drop "." parts and trailing slashes.
    std::string out = fs::path(out_given).lexically_normal().string();
    while (out.size() > 1 && out.back() == '/') out.pop_back();
    const std::string partial = out + ".partial-" + std::to_string(getpid());
    remove_stale_partials(out);
    std::error_code ec;
    fs::remove_all(partial, ec);  // never follows links
    try {
        write(partial);
        struct stat st{};
        if (lstat(out.c_str(), &st) == 0) {
            const std::string old = partial + ".old";
            if (rename(out.c_str(), old.c_str()) != 0)
                dd::fail("%s: cannot replace the existing folder (%s)", out.c_str(), std::strerror(errno));
            fs::remove_all(old, ec);
        }
        if (rename(partial.c_str(), out.c_str()) != 0)
            dd::fail("%s: cannot create the output folder (%s)", out.c_str(), std::strerror(errno));
    } catch (...) {
        fs::remove_all(partial, ec);
        throw;
    }
}
