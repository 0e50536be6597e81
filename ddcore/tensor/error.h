// The runtime reports every failure as a dd::Error carrying one user-facing sentence.
// The C API catches it at the boundary and turns it into a status code + dd_last_error().
#pragma once
#include <cstdarg>
#include <stdexcept>
#include <string>

namespace dd {

// What kind of failure, where the caller needs to tell them apart (the C API's status codes).
// Most errors are General: the calling context decides (bad model file vs bad clip).
enum class ErrorKind { General, Model, Cancelled, Backend, Internal };

class Error : public std::runtime_error {
public:
    explicit Error(const std::string& msg, ErrorKind kind = ErrorKind::General)
        : std::runtime_error(msg), kind_(kind) {}
    ErrorKind kind() const { return kind_; }

private:
    ErrorKind kind_;
};

// printf-style formatting into a std::string.
std::string strfmt(const char* fmt, ...) __attribute__((format(printf, 1, 2)));

// Throw dd::Error with a printf-style message.
[[noreturn]] void fail(const char* fmt, ...) __attribute__((format(printf, 1, 2)));
// The same with an explicit kind.
[[noreturn]] void fail_as(ErrorKind kind, const char* fmt, ...) __attribute__((format(printf, 2, 3)));

} // namespace dd

// Internal invariant check: a violated one is a bug in ddcore, not bad input, but we still
// throw (never abort) so a host application survives and sees the location.
#define DD_CHECK(cond) \
    do { if (!(cond)) ::dd::fail_as(::dd::ErrorKind::Internal, "internal error: %s (%s:%d)", #cond, __FILE__, __LINE__); } while (0)
