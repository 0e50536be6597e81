// Include first in files that reproduce another library's float arithmetic bit for bit (numpy /
// torch in the metrics and colour maps, ggml's reference quantizers): forbids contracting
// a·b + c into one fused multiply-add (GCC's default under -march with FMA). numpy and torch do
// one operation per ufunc / kernel, and ggml's reference is compiled without FMA; a fused a·b + c
// rounds once and can move a value across a truncation boundary or flip a comparison.
#pragma once
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif
