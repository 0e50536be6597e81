#include "cli_args.h"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace dd::cli {

bool parse_int(const std::string& s, long long* out) {
    if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return false;  // strtoll skips spaces
    char* end = nullptr;
    errno = 0;
    const long long v = std::strtoll(s.c_str(), &end, 10);
    if (*end || errno == ERANGE) return false;
    *out = v;
    return true;
}

bool parse_u64(const std::string& s, uint64_t* out) {
    // strtoull accepts "-1" (as 2^64 - 1); a seed or count never starts with a sign.
    if (s.empty() || s[0] < '0' || s[0] > '9') return false;
    char* end = nullptr;
    errno = 0;
    const unsigned long long v = std::strtoull(s.c_str(), &end, 10);
    if (*end || errno == ERANGE) return false;
    *out = v;
    return true;
}

bool parse_double(const std::string& s, double* out) {
    if (s.empty() || std::isspace(static_cast<unsigned char>(s[0]))) return false;  // strtod skips spaces
    char* end = nullptr;
    const double v = std::strtod(s.c_str(), &end);
    if (*end || !std::isfinite(v)) return false;
    *out = v;
    return true;
}

bool parse_float(const std::string& s, float* out) {
    double v = 0;
    if (!parse_double(s, &v) || !std::isfinite(float(v))) return false;
    *out = float(v);
    return true;
}

Args::Args(std::string tool, std::vector<std::string> args, std::string hint)
    : tool_(std::move(tool)), hint_(std::move(hint)), args_(std::move(args)) {}

Args::Args(std::string tool, int argc, char** argv, std::string hint)
    : Args(std::move(tool), std::vector<std::string>(argv + (argc > 0 ? 1 : 0), argv + argc), std::move(hint)) {}

bool Args::next() {
    ++i_;
    return i_ < args_.size();
}

std::string Args::value() {
    if (i_ + 1 >= args_.size()) fail(arg() + " needs a value");
    return args_[++i_];
}

long long Args::integer(long long lo, long long hi) {
    const std::string flag = arg();
    const std::string v = value();
    long long n = 0;
    if (!parse_int(v, &n) || n < lo || n > hi)
        fail(flag + " must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got '" + v + "'");
    return n;
}

uint64_t Args::unsigned64() {
    const std::string flag = arg();
    const std::string v = value();
    uint64_t n = 0;
    if (!parse_u64(v, &n)) fail(flag + " must be an integer in [0, 2^64), got '" + v + "'");
    return n;
}

double Args::number() {
    const std::string flag = arg();
    const std::string v = value();
    double x = 0;
    if (!parse_double(v, &x)) fail(flag + " must be a finite number, got '" + v + "'");
    return x;
}

void Args::fail(const std::string& msg) const {
    std::fprintf(stderr, "%s: %s%s\n", tool_.c_str(), msg.c_str(), hint_.c_str());
    std::exit(2);
}

} // namespace dd::cli
