// Shared helpers for the tests: seeded random data and error measures.
#pragma once
#include <sys/wait.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <random>
#include <stdexcept>
#include <string>
#include <system_error>
#include <vector>

#include "tensor/fnv1a.h"

namespace ddtest {

// The checksum of the GGUF check and the golden quantizer hashes.
using dd::fnv1a;

inline std::vector<float> random_floats(size_t n, uint32_t seed, float lo = -1.0f, float hi = 1.0f) {
    std::mt19937 rng(seed);
    std::uniform_real_distribution<float> dist(lo, hi);
    std::vector<float> v(n);
    for (float& x : v) x = dist(rng);
    return v;
}

// max |a - b| / (max |b| + tiny): a scale-aware error for whole tensors.
inline double max_rel_error(const float* a, const double* b, size_t n) {
    double num = 0, den = 1e-30;
    for (size_t i = 0; i < n; ++i) {
        num = std::fmax(num, std::fabs(double(a[i]) - b[i]));
        den = std::fmax(den, std::fabs(b[i]));
    }
    return num / den;
}

inline double max_rel_error(const std::vector<float>& a, const std::vector<double>& b) {
    return a.size() == b.size() ? max_rel_error(a.data(), b.data(), a.size()) : INFINITY;
}

// Directory with the committed test data (set by CTest; falls back to the source layout).
inline std::string data_dir() {
    const char* d = std::getenv("DD_TEST_DATA");
    return d ? d : "tests/data";
}

// A built tool (CTest sets DD_BIN_DIR), the build folder (DD_BUILD_DIR).
inline std::string tool(const char* name) {
    const char* d = std::getenv("DD_BIN_DIR");
    return std::string(d ? d : "build/bin") + "/" + name;
}

inline std::string build_dir() {
    const char* d = std::getenv("DD_BUILD_DIR");
    return d ? d : "build";
}

// Runs a shell command with stderr folded into stdout; returns its exit code (-1 if it did not
// exit normally) and the output in *out.
inline int run_command(const std::string& cmd, std::string* out) {
    out->clear();
    FILE* p = popen((cmd + " 2>&1").c_str(), "r");
    if (!p) return -1;
    char buf[4096];
    while (size_t n = fread(buf, 1, sizeof buf, p)) out->append(buf, n);
    const int st = pclose(p);
    return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// Raw file writes (parent folders made) and whole-file reads.
inline void write_bytes(const std::string& path, const void* data, size_t n) {
    const std::filesystem::path parent = std::filesystem::path(path).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent);
    std::ofstream f(path, std::ios::binary);
    f.write(static_cast<const char*>(data), std::streamsize(n));
}
inline void write_bytes(const std::string& path, const std::vector<uint8_t>& b) { write_bytes(path, b.data(), b.size()); }
inline void write_text(const std::string& path, const std::string& s) { write_bytes(path, s.data(), s.size()); }
inline std::vector<uint8_t> read_bytes(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    return std::vector<uint8_t>((std::istreambuf_iterator<char>(f)), std::istreambuf_iterator<char>());
}

// A fresh directory under the system temp dir (named TAG-XXXXXX), removed with everything in it
// at scope exit, so test runs leave nothing behind (kept when DD_TEST_KEEP_TMP is set, for
// inspecting what a test wrote).
struct TempDir {
    std::string path;
    explicit TempDir(const std::string& tag = "dd-test") {
        std::string tmpl = (std::filesystem::temp_directory_path() / (tag + "-XXXXXX")).string();
        if (!mkdtemp(&tmpl[0])) throw std::runtime_error("mkdtemp failed for " + tmpl);
        path = tmpl;
    }
    ~TempDir() {
        if (std::getenv("DD_TEST_KEEP_TMP")) return;
        std::error_code ec;
        std::filesystem::remove_all(path, ec);
    }
    TempDir(const TempDir&) = delete;
    TempDir& operator=(const TempDir&) = delete;
    std::string file(const std::string& name) const { return path + "/" + name; }
    std::string operator/(const std::string& name) const { return file(name); }
};

} // namespace ddtest
