// Include first in files that reproduce numpy / torch float arithmetic bit for bit: forbids
// contracting a·b + c into one fused multiply-add (GCC's default under -march with FMA), which
// numpy and torch, doing one operation per ufunc / kernel, never do.
#pragma once
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
