#include "bvh.h"

#include <algorithm>

#include "scene.h"

namespace synth {

namespace {

void build(Scene& s, int node, int first, int count) {
    BvhNode& n = s.bvh[size_t(node)];
    n.lo = s.objects[size_t(first)].lo;
    n.hi = s.objects[size_t(first)].hi;
    Vec3 clo = n.lo + n.hi, chi = clo;  // centroid bound (times 2)
    for (int i = first; i < first + count; ++i) {
        const Object& o = s.objects[size_t(i)];
        for (int k = 0; k < 3; ++k) {
            n.lo[k] = std::min(n.lo[k], o.lo[k]);
            n.hi[k] = std::max(n.hi[k], o.hi[k]);
            clo[k] = std::min(clo[k], o.lo[k] + o.hi[k]);
            chi[k] = std::max(chi[k], o.lo[k] + o.hi[k]);
        }
    }
    if (count <= 2) {
        n.first = first;
        n.count = count;
        return;
    }
    int axis = 0;
    for (int k = 1; k < 3; ++k)
        if (chi[k] - clo[k] > chi[axis] - clo[axis]) axis = k;
    const int half = count / 2;
    auto begin = s.objects.begin() + first;
    std::nth_element(begin, begin + half, begin + count, [axis](const Object& a, const Object& b) {
        return a.lo[axis] + a.hi[axis] < b.lo[axis] + b.hi[axis];
    });
    const int left = int(s.bvh.size());
    s.bvh[size_t(node)].first = left;  // n may dangle after the resize below
    s.bvh[size_t(node)].count = 0;
    s.bvh.resize(s.bvh.size() + 2);
    build(s, left, first, half);
    build(s, left + 1, first + half, count - half);
}

} // namespace

void build_bvh(Scene& s) {
    s.bvh.assign(1, BvhNode{});
    if (!s.objects.empty()) build(s, 0, 0, int(s.objects.size()));
}

} // namespace synth
