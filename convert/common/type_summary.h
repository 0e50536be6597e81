// Per-type totals of a written model (tensors, parameters, bytes) and why tensors did not get
// the requested type, printed at the end of dd-convert and dd-quantize.
#pragma once
#include <cstdint>
#include <cstdio>
#include <map>
#include <string>

#include "tensor/dtype.h"
#include "type_rules.h"

namespace dd {

struct TypeTotals {
    int64_t tensors = 0, params = 0;
    uint64_t bytes = 0;
};

class TypeSummary {
public:
    void add(DType type, TypeReason reason, int64_t params, uint64_t bytes);
    const std::map<DType, TypeTotals>& by_type() const { return by_type_; }
    const std::map<TypeReason, int64_t>& reasons() const { return reasons_; }
    TypeTotals total() const;
    // A table, one row per type, then a total row and the reasons.
    void print(FILE* out) const;

private:
    std::map<DType, TypeTotals> by_type_;
    std::map<TypeReason, int64_t> reasons_;
};

// "7.18 GB" (decimal units, like the size table in gguf-weights/README.md).
std::string human_bytes(uint64_t n);

} // namespace dd
