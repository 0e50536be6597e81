// Assigns every computed tensor an offset in one activation arena so that tensors whose
// lifetimes do not overlap share memory. Views own no storage; they keep their root alive.
#pragma once
#include <cstddef>
#include <vector>

#include "graph.h"

namespace dd {

struct MemoryPlan {
    std::vector<Tensor*> order;      // execution order (Graph::schedule)
    std::vector<size_t> offset;      // by tensor id; meaningful for planned (non-leaf, non-view) nodes
    std::vector<bool> planned;       // by tensor id
    size_t arena_bytes = 0;          // peak: the arena size the plan needs
    size_t naive_bytes = 0;          // sum of all planned tensors, for comparison
};

constexpr size_t kArenaAlign = 64;

// Liveness-based first-fit placement over the schedule.
MemoryPlan plan_memory(const Graph& g);

} // namespace dd
