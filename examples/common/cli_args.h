// Command-line parsing shared by the dd-* tools: one walk over the arguments, strict numbers,
// and one form of usage error. std::atoi/std::atof read "abc" or "4x" as 0 or 4 without a word;
// these reject anything that is not a whole, finite number.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "tensor/error.h"

namespace dd::cli {

// The whole of s as a number; false for an empty string, leading spaces, trailing characters,
// overflow, or (for
// parse_double and parse_float) a value that is not finite in that type.
bool parse_int(const std::string& s, long long* out);
bool parse_u64(const std::string& s, uint64_t* out);
bool parse_double(const std::string& s, double* out);
bool parse_float(const std::string& s, float* out);

// Walks a tool's arguments. A usage error prints "TOOL: MESSAGE" and the hint to stderr and
// exits with status 2, the code every dd-* tool gives a bad command line; nothing has been
// read or written when arguments are parsed, so there is nothing to clean up.
class Args {
public:
    // hint: appended to every usage error, e.g. " (see dd-eval --help)".
    Args(std::string tool, std::vector<std::string> args, std::string hint = "");
    Args(std::string tool, int argc, char** argv, std::string hint = "");

    bool next();                      // moves to the next argument; false after the last
    const std::string& arg() const { return args_[i_]; }
    bool is_option() const { return !arg().empty() && arg()[0] == '-'; }  // "-" too: no tool reads stdin

    // The current option's value: the next argument ("--x needs a value" when there is none).
    std::string value();
    // The value as an integer in [lo, hi], or as an unsigned 64-bit integer.
    long long integer(long long lo, long long hi);
    uint64_t unsigned64();
    // The value as a finite number; the caller checks its range with a message in its own units.
    double number();

    // parse(value()) for a parser that throws dd::Error on a bad value (the library's type and
    // rule parsers); its message becomes the usage error.
    template <class Parse> auto parsed(Parse&& parse) {
        const std::string v = value();
        try {
            return parse(v);
        } catch (const dd::Error& e) {
            fail(e.what());
        }
    }

    [[noreturn]] void fail(const std::string& msg) const;

private:
    std::string tool_, hint_;
    std::vector<std::string> args_;
    size_t i_ = size_t(-1);
};

} // namespace dd::cli
