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

namespace {

// The current option's value, parsed and accepted by ok; else "FLAG must be EXPECTED, got 'V'".
template <class T, class Ok>
T checked_value(Args& args, bool (*parse)(const std::string&, T*), Ok ok, const std::string& expected) {
    const std::string flag = args.arg();
    const std::string v = args.value();
    T x{};
    if (!parse(v, &x) || !ok(x)) args.fail(flag + " must be " + expected + ", got '" + v + "'");
    return x;
}

} // namespace

long long Args::integer(long long lo, long long hi) {
    return checked_value<long long>(
        *this, parse_int, [&](long long n) { return n >= lo && n <= hi; },
        "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

uint64_t Args::unsigned64() {
    return checked_value<uint64_t>(*this, parse_u64, [](uint64_t) { return true; }, "an integer in [0, 2^64)");
}

double Args::number() {
    return checked_value<double>(*this, parse_double, [](double) { return true; }, "a finite number");
}

void Args::fail(const std::string& msg) const {
    std::fprintf(stderr, "%s: %s%s\n", tool_.c_str(), msg.c_str(), hint_.c_str());
    std::exit(2);
}

} // namespace dd::cli
