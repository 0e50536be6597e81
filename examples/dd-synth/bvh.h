// A bounding-volume hierarchy over the scene's objects (median splits on the longest axis), so a
// ray visits a handful of objects instead of all of them. Built once after the scene is made;
// it reorders Scene::objects.
#pragma once
#include <vector>

#include "vec.h"

namespace synth {

struct Scene;

struct BvhNode {
    Vec3 lo, hi;
    int first = 0;  // leaf: first object; inner: index of the left child (the right one follows)
    int count = 0;  // objects in a leaf; 0 for an inner node
};

void build_bvh(Scene& s);

} // namespace synth
