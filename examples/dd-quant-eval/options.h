// dd-quant-eval's command line.
#pragma once
#include <string>
#include <vector>

#include "tensor/dtype.h"

namespace ddqe {

struct Options {
    std::string model, clip;
    std::vector<dd::DType> types;
    std::vector<std::string> recipes;
    bool sensitivity = false;
    double budget_gb = 0;        // 0: rank only, propose nothing
    std::string csv, plot, recipe_out;
    int threads = 0;
    bool quiet = false;          // no progress on stderr
};

extern const char* const kDefaultTypes;
void print_usage(FILE* out);
// Parses argv; exits 0 after --help and 2 on a usage error (with a message on stderr).
Options parse_options(int argc, char** argv);

} // namespace ddqe
