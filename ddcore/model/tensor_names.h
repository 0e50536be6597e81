// The one table from upstream state-dict keys (DrivingDepth / DA3 NestedDepthAnything3Net) to
// our short GGUF tensor names (GGUF allows 63 bytes). Model code looks weights up by the GGUF
// names; the converter maps with this table. Scheme (documented in gguf-weights/README.md):
//
//   da3.backbone.pretrained.blocks.N.                 -> anyview.blk.N.
//   da3.backbone.pretrained.cross_attn_blocks_v2.0.   -> adapter.xmodal.
//   da3.backbone.pretrained.cross_attn_blocks_v2.1.   -> adapter.xview.
//   da3.backbone.pretrained.depth_encoder.            -> adapter.denc.
//   da3.backbone.pretrained.                          -> anyview.
//   da3_metric.backbone.pretrained.blocks.N.          -> metric.blk.N.
//   da3_metric.backbone.pretrained.                   -> metric.
//   da3.head.                                         -> anyview_head.
//   da3_metric.head.                                  -> metric_head.
//   da3.pix_scale_head.                               -> pixscale_head.
//   da3.cam_enc.                                      -> cam_enc.
//   da3.cam_dec.                                      -> cam_dec.
// then, in the rest of the key: "scratch." is dropped, "refinenet" -> "ref",
// "resConfUnit" -> "rcu". Everything else (".weight", ".bias", ".gamma", indices) is kept.
// Example: da3.pix_scale_head.scratch.refinenet2.resConfUnit_depth.4.weight
//       -> pixscale_head.ref2.rcu_depth.4.weight
#pragma once
#include <string>

namespace dd {

enum class NameStatus {
    Mapped,   // a tensor the runtime uses (or may use: cam_dec)
    Skipped,  // official-only and never used: da3.gs_head.*, the DualDPT aux branch (*_aux*)
    Unknown,  // not part of any model we know
};

struct MappedName {
    NameStatus status;
    std::string gguf;  // set when Mapped
};

// Removes the "model." wrapper of HF files the way the upstream runner does: a key that starts
// with "model." has every "model." substring removed; other keys are returned unchanged.
std::string strip_model_prefix(const std::string& key);

// Maps a bare upstream key (no "model." prefix; see strip_model_prefix).
MappedName map_upstream_name(const std::string& key);

// The inverse for mapped names: "anyview.blk.0.attn.qkv.weight" ->
// "da3.backbone.pretrained.blocks.0.attn.qkv.weight". Empty if `gguf` is not one of ours.
std::string upstream_name(const std::string& gguf);

} // namespace dd
