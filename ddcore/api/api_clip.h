// dd_clip (caller memory, C structs) → RawClip, with every field checked.
#pragma once
#include "dd.h"
#include "pipeline/clip.h"

namespace dd {

RawClip raw_clip_from_c(const dd_clip& c);

} // namespace dd
