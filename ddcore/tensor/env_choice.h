// Run-time switches read from the environment (DD_CONV=gemm|winograd, DD_CUDA_ATTN=...): Enum's
// first value is Auto, the ones after it are named by `names` in order. Unset, empty or unknown
// values give Auto, so a stray variable can never stop a run.
#pragma once
#include <cstdlib>
#include <cstring>
#include <initializer_list>

namespace dd {

template <class Enum>
Enum env_choice(const char* var, std::initializer_list<const char*> names) {
    const char* env = std::getenv(var);
    if (!env) return Enum(0);
    int value = 1;
    for (const char* name : names) {
        if (std::strcmp(env, name) == 0) return Enum(value);
        ++value;
    }
    return Enum(0);
}

} // namespace dd
