#include "planner.h"

#include <algorithm>
#include <iterator>
#include <list>

#include "error.h"

namespace dd {

static size_t align_up(size_t n) { return (n + kArenaAlign - 1) / kArenaAlign * kArenaAlign; }

// Free space as sorted, coalesced [begin, end) ranges; the arena grows at the top as needed.
class FreeList {
public:
    size_t allocate(size_t size) {
        auto best = ranges_.end();
        for (auto it = ranges_.begin(); it != ranges_.end(); ++it)  // best fit keeps holes small
            if (it->second - it->first >= size && (best == ranges_.end() || it->second - it->first < best->second - best->first))
                best = it;
        if (best != ranges_.end()) {
            size_t at = best->first;
            best->first += size;
            if (best->first == best->second) ranges_.erase(best);
            return at;
        }
        // Extend the top: reuse a free range that touches the end of the arena.
        if (!ranges_.empty() && ranges_.back().second == top_) {
            size_t at = ranges_.back().first;
            ranges_.pop_back();
            top_ = at + size;
            return at;
        }
        size_t at = top_;
        top_ += size;
        return at;
    }
    void release(size_t at, size_t size) {
        auto it = std::lower_bound(ranges_.begin(), ranges_.end(), std::make_pair(at, at));
        it = ranges_.insert(it, {at, at + size});
        if (std::next(it) != ranges_.end() && std::next(it)->first == it->second) {
            it->second = std::next(it)->second;
            ranges_.erase(std::next(it));
        }
        if (it != ranges_.begin() && std::prev(it)->second == it->first) {
            std::prev(it)->second = it->second;
            ranges_.erase(it);
        }
    }
    size_t top() const { return top_; }

private:
    std::vector<std::pair<size_t, size_t>> ranges_;
    size_t top_ = 0;
};

MemoryPlan plan_memory(const Graph& g, const std::vector<Tensor*>& storage_of) {
    MemoryPlan p;
    p.order = g.schedule();
    const size_t n = g.size();
    p.offset.assign(n, 0);
    p.planned.assign(n, false);

    auto shared = [&](Tensor* t) { return size_t(t->id) < storage_of.size() ? storage_of[size_t(t->id)] : nullptr; };
    auto root = [&](Tensor* t) {
        Tensor* r = t->view_src ? t->view_src : t;
        Tensor* s = shared(r);
        return s ? s : r;
    };
    // Last step at which each storage root is read (outputs: never released).
    std::vector<int> last_use(n, -1);
    for (int step = 0; step < int(p.order.size()); ++step) {
        Tensor* t = p.order[step];
        last_use[root(t)->id] = std::max(last_use[root(t)->id], step);
        for (Tensor* s : t->src)
            if (s) last_use[root(s)->id] = std::max(last_use[root(s)->id], step);
    }
    std::vector<bool> pinned(n, false);
    for (Tensor* out : g.outputs()) pinned[root(out)->id] = true;

    std::vector<std::vector<Tensor*>> dies_after(p.order.size());
    FreeList free;
    for (int step = 0; step < int(p.order.size()); ++step) {
        Tensor* t = p.order[step];
        if (Tensor* owner = shared(t)) {
            p.offset[t->id] = p.offset[owner->id];  // computed into owner's storage
        } else if (t->op != Op::View) {
            size_t size = align_up(t->nbytes());
            p.offset[t->id] = free.allocate(size);
            p.planned[t->id] = true;
            p.naive_bytes += size;
            if (!pinned[t->id]) dies_after[std::max(step, last_use[t->id])].push_back(t);
        }
        // Release storage whose last reader ran at this step.
        for (Tensor* dead : dies_after[step]) free.release(p.offset[dead->id], align_up(dead->nbytes()));
    }
    p.arena_bytes = free.top();
    return p;
}

} // namespace dd
