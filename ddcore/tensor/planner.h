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
// storage_of (by tensor id, may be empty): a node whose value a backend computes straight into
// the storage of an earlier node (e.g. an activation fused into the matmul before it) gets
// that node's offset instead of its own, and keeps it alive like a view.
MemoryPlan plan_memory(const Graph& g, const std::vector<Tensor*>& storage_of = {});

} // namespace dd
