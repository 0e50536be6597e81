#include "raycast.h"

#include <algorithm>
#include <limits>

namespace synth {

namespace {

constexpr double kEps = 1e-6;

struct Slab {
    Vec3 inv;  // 1 / d per axis (±inf for an axis-parallel ray)
};

// Entry and exit t of the box [lo, hi]; entry axis in *axis.
inline bool slab(const Ray& r, const Slab& sl, const Vec3& lo, const Vec3& hi, double* t0, double* t1, int* axis) {
    double a = -std::numeric_limits<double>::infinity(), b = std::numeric_limits<double>::infinity();
    int ax = 0;
    for (int k = 0; k < 3; ++k) {
        double n = (lo[k] - r.o[k]) * sl.inv[k], f = (hi[k] - r.o[k]) * sl.inv[k];
        if (n > f) std::swap(n, f);
        if (n > a) a = n, ax = k;
        b = std::min(b, f);
    }
    *t0 = a;
    *t1 = b;
    *axis = ax;
    return a <= b && b > kEps;
}

Slab make_slab(const Ray& r) { return Slab{{1.0 / r.d.x, 1.0 / r.d.y, 1.0 / r.d.z}}; }

// Walks the BVH nearest-first; visit(object) tests its boxes and may lower *best. Stops early
// when visit returns true (any-hit queries).
template <class Visit> void traverse(const Scene& s, const Ray& r, const Slab& sl, const double* best, Visit&& visit) {
    if (s.objects.empty()) return;
    int stack[64], top = 0;
    stack[top++] = 0;
    while (top) {
        const BvhNode& n = s.bvh[size_t(stack[--top])];
        double t0, t1;
        int ax;
        if (!slab(r, sl, n.lo, n.hi, &t0, &t1, &ax) || t0 >= *best) continue;
        if (n.count) {
            for (int i = n.first; i < n.first + n.count; ++i)
                if (visit(s.objects[size_t(i)])) return;
            continue;
        }
        // Push the farther child first so the nearer one is visited first.
        double ta, tb;
        const BvhNode &a = s.bvh[size_t(n.first)], &b = s.bvh[size_t(n.first + 1)];
        const bool ha = slab(r, sl, a.lo, a.hi, &ta, &t1, &ax), hb = slab(r, sl, b.lo, b.hi, &tb, &t1, &ax);
        if (ha && hb) {
            stack[top++] = ta < tb ? n.first + 1 : n.first;
            stack[top++] = ta < tb ? n.first : n.first + 1;
        } else if (ha) {
            stack[top++] = n.first;
        } else if (hb) {
            stack[top++] = n.first + 1;
        }
    }
}

} // namespace

bool cast(const Scene& s, const Ray& r, double t_max, Hit* hit) {
    double best = t_max;
    const Box* best_box = nullptr;
    int best_axis = 0;
    bool ground = false;
    if (r.d.z < 0) {
        const double t = -r.o.z / r.d.z;
        if (t > kEps && t < best) best = t, ground = true;
    }
    const Slab sl = make_slab(r);
    traverse(s, r, sl, &best, [&](const Object& o) {
        double t0, t1;
        int ax;
        if (!slab(r, sl, o.lo, o.hi, &t0, &t1, &ax) || t0 >= best) return false;
        for (int i = o.first; i < o.first + o.count; ++i) {
            const Box& b = s.boxes[size_t(i)];
            if (!slab(r, sl, b.lo, b.hi, &t0, &t1, &ax) || t0 < kEps || t0 >= best) continue;
            best = t0, best_box = &b, best_axis = ax, ground = false;
        }
        return false;
    });
    if (!best_box && !ground) return false;
    hit->t = best;
    hit->p = r.o + r.d * best;
    if (ground) {
        hit->p.z = 0;
        hit->n = {0, 0, 1};
        hit->material = Material::Ground;
        hit->tint = 0;
        hit->box = nullptr;
        return true;
    }
    hit->n = {0, 0, 0};
    hit->n[best_axis] = r.d[best_axis] > 0 ? -1 : 1;
    // Snap the point onto the face so textures see the exact plane.
    hit->p[best_axis] = r.d[best_axis] > 0 ? best_box->lo[best_axis] : best_box->hi[best_axis];
    hit->material = best_box->material;
    hit->tint = best_box->tint;
    hit->box = best_box;
    return true;
}

bool occluded(const Scene& s, const Ray& r, double t_max) {
    if (r.d.z < 0) {
        const double t = -r.o.z / r.d.z;
        if (t > kEps && t < t_max) return true;
    }
    const Slab sl = make_slab(r);
    bool found = false;
    traverse(s, r, sl, &t_max, [&](const Object& o) {
        double t0, t1;
        int ax;
        if (!slab(r, sl, o.lo, o.hi, &t0, &t1, &ax) || t0 >= t_max) return false;
        for (int i = o.first; i < o.first + o.count; ++i) {
            const Box& b = s.boxes[size_t(i)];
            if (slab(r, sl, b.lo, b.hi, &t0, &t1, &ax) && t0 >= kEps && t0 < t_max) return found = true;
        }
        return false;
    });
    return found;
}

} // namespace synth
