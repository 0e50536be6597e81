// What the seed writers (make_*_seeds) share: the output folder from the command line, and
// whole-file writes that stop the writer when they fail.
#pragma once
#include <cstdio>
#include <cstdlib>
#include <string>

// argv[1], the folder the seeds go to; a usage line and exit code 2 otherwise.
inline std::string seed_dir(int argc, char** argv) {
    if (argc != 2) {
        std::fprintf(stderr, "usage: %s OUT_DIR\n", argc > 0 ? argv[0] : "make_seeds");
        std::exit(2);
    }
    return argv[1];
}

inline void write_seed(const std::string& path, const void* data, size_t n) {
    FILE* f = std::fopen(path.c_str(), "wb");
    if (!f || std::fwrite(data, 1, n, f) != n || std::fclose(f) != 0) {
        std::perror(path.c_str());
        std::exit(1);
    }
}
inline void write_seed(const std::string& path, const std::string& bytes) { write_seed(path, bytes.data(), bytes.size()); }
