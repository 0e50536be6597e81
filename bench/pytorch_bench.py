#!/usr/bin/env python3
"""PyTorch side of the drivingdepth.cpp CPU benchmark.

Builds the upstream DrivingDepth network (NestedDepthAnything3Net from the upstream
configs/drivingdepth.yaml), loads the same random weights that dd-bench runs (from our GGUF
file, undoing the layout documented in gguf-weights/README.md, or from an upstream-layout
safetensors file), and times forward passes on the CPU with a given thread count or on a CUDA
GPU, in fp32 or under bf16 autocast (on the GPU what the upstream runner's accelerate
`mixed_precision: bf16` does: fp32 weights, `torch.autocast("cuda", dtype=torch.bfloat16)`;
on the CPU `torch.autocast("cpu", ...)`, beside our cpu:bf16).

What one timed forward is: the network only, the same graph that `dd-bench model` runs --
`model.da3(images, w2c, K, sp_depth=prompt, views=V)` (camera encoder, ViT-G backbone with the
sparse-depth adapter, DualDPT head, pixel-scale head) followed by `model.da3_metric(images)`
(ViT-L backbone, DPT head with sky). The ROE global scale and the sky fill that
NestedDepthAnything3Net.forward adds after that are post-processing of our pipeline layer and
are timed by neither side.

No upstream code lives in this repository: the upstream package is imported at run time from
the path given with --upstream (see bench/README.md for how to get it).

Prints one JSON object on stdout; progress goes to stderr.
"""

from __future__ import annotations

import argparse
import importlib.abc
import importlib.util
import json
import math
import os
import resource
import sys
import time
import types

# Modules that DrivingDepth @ aef4eb7 imports but does not contain (they were not committed
# upstream). They are the unchanged Depth-Anything-3 helpers of the same names; when the
# DrivingDepth tree lacks one, it is loaded from the Depth-Anything-3 tree given with --da3.
DA3_FALLBACK = {
    "drivingdepth.model.dinov2.layers.layer_scale": "model/dinov2/layers/layer_scale.py",
    "drivingdepth.model.dinov2.layers.mlp": "model/dinov2/layers/mlp.py",
    "drivingdepth.model.dinov2.layers.patch_embed": "model/dinov2/layers/patch_embed.py",
    "drivingdepth.model.dinov2.layers.rope": "model/dinov2/layers/rope.py",
    "drivingdepth.model.dinov2.layers.swiglu_ffn": "model/dinov2/layers/swiglu_ffn.py",
    "drivingdepth.model.utils.attention": "model/utils/attention.py",
    "drivingdepth.model.utils.block": "model/utils/block.py",
}


def log(*args):
    print("[pytorch_bench]", *args, file=sys.stderr, flush=True)


def die(msg: str):
    print(f"pytorch_bench: {msg}", file=sys.stderr)
    sys.exit(2)


def find_package_root(path: str, package: str, marker: str) -> str:
    """The directory that holds `package/marker`: PATH/src or PATH itself."""
    for cand in (os.path.join(path, "src"), path):
        if os.path.isfile(os.path.join(cand, package, marker)):
            return cand
    die(f"{path}: no {package}/{marker} under it or under its src/ "
        f"(expected a checkout of the upstream repository)")


class _Da3Fallback(importlib.abc.MetaPathFinder):
    """Last-resort finder: serves the DA3_FALLBACK modules from the Depth-Anything-3 tree."""

    def __init__(self, da3_pkg_dir: str | None):
        self.da3_pkg_dir = da3_pkg_dir
        self.used: list[str] = []

    def find_spec(self, fullname, path=None, target=None):
        rel = DA3_FALLBACK.get(fullname)
        if rel is None:
            return None
        if self.da3_pkg_dir is None:
            die(f"the DrivingDepth tree has no module {fullname}; pass --da3 PATH "
                f"(a Depth-Anything-3 checkout) to take it from depth_anything_3/{rel}")
        file = os.path.join(self.da3_pkg_dir, rel)
        if not os.path.isfile(file):
            die(f"{file}: not found (needed for {fullname})")
        self.used.append(fullname)
        return importlib.util.spec_from_file_location(fullname, file)


def setup_upstream(upstream: str, da3: str | None, allow_xformers: bool) -> dict:
    info = {}
    root = find_package_root(upstream, "drivingdepth", "cfg.py")
    sys.path.insert(0, root)
    da3_pkg = None
    if da3:
        da3_pkg = os.path.join(find_package_root(da3, "depth_anything_3", "model/da3.py"), "depth_anything_3")
    finder = _Da3Fallback(da3_pkg)
    sys.meta_path.append(finder)  # after the normal finders: the DrivingDepth file wins if it exists
    if not allow_xformers:
        # xformers is a GPU library; on the CPU the upstream SwiGLU falls back to plain PyTorch.
        sys.modules["xformers"] = None
        sys.modules["xformers.ops"] = None
    try:
        import utils3d  # noqa: F401  (needed only by the ROE scale fit, which is not timed)
        info["utils3d"] = "installed"
    except ImportError:
        stub = types.ModuleType("utils3d")

        def _missing(*_a, **_k):
            raise RuntimeError("utils3d is not installed (only the ROE post-processing needs it)")

        stub.pt = types.SimpleNamespace(masked_nearest_resize=_missing)
        sys.modules["utils3d"] = stub
        info["utils3d"] = "stub (not installed; only ROE post-processing uses it, not timed)"
    info["upstream_root"] = root
    info["finder"] = finder
    return info


# ---------------------------------------------------------------------------------------------
# GGUF -> upstream state dict (inverse of ddcore/model/tensor_names.cpp and the layout table of
# gguf-weights/README.md section 3.1)
# ---------------------------------------------------------------------------------------------
PREFIXES = [  # (upstream, gguf, head) -- most specific first, as in tensor_names.cpp
    ("da3.backbone.pretrained.blocks.", "anyview.blk.", False),
    ("da3.backbone.pretrained.cross_attn_blocks_v2.0.", "adapter.xmodal.", False),
    ("da3.backbone.pretrained.cross_attn_blocks_v2.1.", "adapter.xview.", False),
    ("da3.backbone.pretrained.depth_encoder.", "adapter.denc.", False),
    ("da3.backbone.pretrained.", "anyview.", False),
    ("da3_metric.backbone.pretrained.blocks.", "metric.blk.", False),
    ("da3_metric.backbone.pretrained.", "metric.", False),
    ("da3.head.", "anyview_head.", True),
    ("da3_metric.head.", "metric_head.", True),
    ("da3.pix_scale_head.", "pixscale_head.", True),
    ("da3.cam_enc.", "cam_enc.", False),
    ("da3.cam_dec.", "cam_dec.", False),
]


def upstream_name(gguf_name: str) -> str | None:
    for up, gg, head in PREFIXES:
        if not gguf_name.startswith(gg):
            continue
        rest = gguf_name[len(gg):]
        out, i = [], 0
        while i < len(rest):
            if rest.startswith("ref", i) and i + 3 < len(rest) and rest[i + 3].isdigit():
                out.append("refinenet")
                i += 3
            elif rest.startswith("rcu", i):
                out.append("resConfUnit")
                i += 3
            else:
                out.append(rest[i])
                i += 1
        rest = "".join(out)
        if head and not rest.startswith(("norm.", "projects.", "resize_layers.")):
            rest = "scratch." + rest
        return up + rest
    return None


def is_conv_transpose(upstream: str) -> bool:
    # DPT-family heads: resize_layers.0 / .1 are ConvTranspose2d (k = s = 4, 2)
    return upstream.endswith((".resize_layers.0.weight", ".resize_layers.1.weight"))


def gguf_metadata(reader, key, default=None):
    f = reader.fields.get(key)
    if f is None:
        return default
    v = f.parts[f.data[0]]
    return v.tolist()[0] if hasattr(v, "tolist") and len(v) == 1 else v


def load_gguf_state_dict(path: str, expected: dict):
    """Returns {upstream key: float32 tensor} with the shapes of `expected` (key -> shape)."""
    import numpy as np
    import torch
    import gguf
    from gguf import GGMLQuantizationType as Q

    reader = gguf.GGUFReader(path, "r")
    arch = gguf_metadata(reader, "general.architecture")
    if isinstance(arch, np.ndarray):
        arch = bytes(arch).decode()
    if arch != "drivingdepth":
        die(f"{path}: general.architecture is {arch!r}, expected 'drivingdepth'")
    sd, types_seen = {}, {}
    for t in reader.tensors:
        key = upstream_name(t.name)
        if key is None:
            die(f"{path}: tensor '{t.name}' has no upstream name (not in the tensor-name table)")
        if key not in expected:
            die(f"{path}: tensor '{t.name}' (upstream '{key}') is not a parameter of the upstream "
                f"model built from drivingdepth.yaml")
        qt = Q(t.tensor_type)
        types_seen[qt.name] = types_seen.get(qt.name, 0) + 1
        if qt == Q.F32:
            a = np.asarray(t.data, dtype=np.float32)
        elif qt in (Q.F16,):
            a = np.asarray(t.data).astype(np.float32)
        else:  # BF16 and block quantizations: gguf's reference dequantizer
            a = gguf.quants.dequantize(t.data, qt).astype(np.float32, copy=False)
        # numpy shape is the reversed GGUF ne, i.e. PyTorch order -- except the ConvTranspose
        # kernels, stored as ne {in, k, k, out} (numpy (out, k, k, in)) for W (in, out, k, k).
        ne = [int(x) for x in t.shape]
        a = a.reshape(list(reversed(ne)))
        if is_conv_transpose(key):
            a = a.transpose(3, 0, 1, 2)
        shape = expected[key]
        if a.size != math.prod(shape):
            die(f"{path}: tensor '{t.name}' has {a.size} elements, upstream '{key}' has shape {tuple(shape)}")
        sd[key] = torch.from_numpy(np.ascontiguousarray(a).reshape(shape).copy())
    missing = sorted(set(expected) - set(sd))
    if missing:
        die(f"{path}: {len(missing)} upstream parameters are not in the file, e.g. {missing[:3]} "
            f"(a DrivingDepth file is needed: dd-convert --random --preset drivingdepth-giant-large)")
    meta = {
        "image_h": int(gguf_metadata(reader, "drivingdepth.pre.image_h", 280)),
        "image_w": int(gguf_metadata(reader, "drivingdepth.pre.image_w", 504)),
        "gguf_types": types_seen,
    }
    return sd, meta


def load_safetensors_state_dict(path: str):
    from safetensors.torch import load_file

    raw = load_file(path)
    sd = {}
    for k, v in raw.items():  # the upstream runner's rule: every "model." of a key starting with it
        sd[k.replace("model.", "") if k.startswith("model.") else k] = v.float()
    return sd


# ---------------------------------------------------------------------------------------------
# inputs: same shapes and distributions as examples/dd-bench/bench_model.cpp
# ---------------------------------------------------------------------------------------------
def make_inputs(T: int, V: int, H: int, W: int, prompt_channels: int, seed: int):
    import torch

    g = torch.Generator().manual_seed(seed)
    N = T * V
    images = torch.rand(1, N, 3, H, W, generator=g) * 4.0 - 2.0
    sp_depth = torch.rand(1, N, prompt_channels, H, W, generator=g)
    w2c = torch.zeros(1, N, 4, 4)
    K = torch.zeros(1, N, 3, 3)
    for t in range(T):  # a ring of V cameras looking outwards, moving forward 1 m per frame
        for v in range(V):
            s = t * V + v
            a = 2.0 * math.pi * v / V
            E = w2c[0, s]
            E[0, 0] = math.cos(a)
            E[0, 2] = -math.sin(a)
            E[1, 1] = 1
            E[2, 0] = math.sin(a)
            E[2, 2] = math.cos(a)
            E[2, 3] = -float(t) * math.cos(a)
            E[3, 3] = 1
            K[0, s, 0, 0] = K[0, s, 1, 1] = 0.8 * W
            K[0, s, 0, 2] = W / 2
            K[0, s, 1, 2] = H / 2
            K[0, s, 2, 2] = 1
    return images, w2c, K, sp_depth


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--upstream", required=True,
                    help="checkout of HCaelrs/DrivingDepth (the directory holding src/drivingdepth)")
    ap.add_argument("--da3", help="checkout of ByteDance-Seed/Depth-Anything-3, for the helper modules "
                                  "the DrivingDepth tree lacks")
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", help="our GGUF file (the one dd-bench runs); any dtype, dequantized to fp32")
    src.add_argument("--safetensors", help="an upstream-layout safetensors state dict (keys da3.* / da3_metric.*, "
                                           "optionally with the 'model.' prefix)")
    ap.add_argument("--frames", type=int, default=1)
    ap.add_argument("--views", type=int, default=6)
    ap.add_argument("--threads", type=int, default=os.cpu_count())
    ap.add_argument("--warmup", type=int, default=1, help="untimed forwards first (default 1)")
    ap.add_argument("--runs", type=int, default=1, help="timed forwards (default 1)")
    ap.add_argument("--height", type=int, help="image height (default: from the GGUF, else 280)")
    ap.add_argument("--width", type=int, help="image width (default: from the GGUF, else 504)")
    ap.add_argument("--seed", type=int, default=1, help="seed of the random inputs")
    ap.add_argument("--allow-xformers", action="store_true",
                    help="let the upstream SwiGLU use xformers if installed (default: plain PyTorch)")
    ap.add_argument("--device", default="cpu", choices=["cpu", "cuda"],
                    help="where the forward runs (default cpu)")
    ap.add_argument("--precision", default="fp32", choices=["fp32", "bf16"],
                    help="fp32, or bf16 autocast (on CUDA as the upstream runner; on the CPU "
                         "torch.autocast('cpu'), the counterpart of our cpu:bf16; default fp32)")
    ap.add_argument("--json", help="also write the JSON result to this file")
    args = ap.parse_args()
    if args.frames < 1 or args.views < 1 or args.threads < 1 or args.runs < 1 or args.warmup < 0:
        die("--frames, --views, --threads and --runs must be positive, --warmup non-negative")

    t_start = time.perf_counter()
    up = setup_upstream(args.upstream, args.da3, args.allow_xformers)
    import torch

    torch.set_num_threads(args.threads)
    from drivingdepth.cfg import create_object, load_config

    cfg_path = os.path.join(up["upstream_root"], "drivingdepth", "configs", "drivingdepth.yaml")
    cfg = load_config(cfg_path)
    os.environ.setdefault("DA3_LOG_LEVEL", "WARN")

    meta = {}
    if args.model:
        log(f"building the upstream model on the meta device, weights from {args.model}")
        with torch.device("meta"):
            model = create_object(cfg)
        expected = {k: list(v.shape) for k, v in model.state_dict().items()}
        sd, meta = load_gguf_state_dict(args.model, expected)
        model.load_state_dict(sd, strict=True, assign=True)
        del sd
        left = [n for n, p in list(model.named_parameters()) + list(model.named_buffers()) if p.is_meta]
        if left:
            die(f"{len(left)} tensors were not loaded, e.g. {left[:3]}")
        weights = {"source": "gguf", "path": args.model, "types": meta["gguf_types"]}
    else:
        log(f"building the upstream model, weights from {args.safetensors}")
        model = create_object(cfg)
        res = model.load_state_dict(load_safetensors_state_dict(args.safetensors), strict=False)
        weights = {"source": "safetensors", "path": args.safetensors,
                   "missing": len(res.missing_keys), "unexpected": len(res.unexpected_keys)}
        if res.missing_keys:
            log(f"warning: {len(res.missing_keys)} parameters not in the file keep their init "
                f"(as the upstream runner's strict=False load does), e.g. {res.missing_keys[:3]}")
    model = model.float().eval()
    if args.device == "cuda":
        if not torch.cuda.is_available():
            die("--device cuda: PyTorch sees no CUDA device")
        model = model.cuda()
    n_params = sum(p.numel() for p in model.parameters())
    H = args.height or meta.get("image_h", 280)
    W = args.width or meta.get("image_w", 504)
    prompt_channels = model.da3.backbone.pretrained.channel_prompt_da
    images, w2c, K, sp_depth = make_inputs(args.frames, args.views, H, W, prompt_channels, args.seed)
    if args.device == "cuda":
        images, w2c, K, sp_depth = (x.cuda() for x in (images, w2c, K, sp_depth))
    cuda = args.device == "cuda"

    def sync():
        if cuda:
            torch.cuda.synchronize()

    def autocast():
        return torch.autocast(args.device, dtype=torch.bfloat16, enabled=args.precision == "bf16")
    load_s = time.perf_counter() - t_start
    log(f"{n_params:,} parameters, load {load_s:.1f} s; clip {args.frames}x{args.views} at {W}x{H}, "
        f"{torch.get_num_threads()} threads")

    def forward():
        c0 = time.process_time()
        sync()
        t0 = time.perf_counter()
        with autocast():
            out = model.da3(images, w2c, K, sp_depth=sp_depth, views=args.views)
            sync()
            t1 = time.perf_counter()
            metric = model.da3_metric(images)
            sync()
        t2 = time.perf_counter()
        return out, metric, t2 - t0, t1 - t0, t2 - t1, time.process_time() - c0

    runs = []
    with torch.inference_mode():
        for i in range(args.warmup + args.runs):
            out, metric, wall, anyview_s, metric_s, cpu_s = forward()
            kind = "warm-up" if i < args.warmup else "timed"
            log(f"{kind} forward {i + 1}: {wall:.3f} s (any-view branch {anyview_s:.3f} s, metric {metric_s:.3f} s; "
                f"process CPU time {cpu_s:.1f} s; load average {os.getloadavg()[0]:.1f})")
            if i >= args.warmup:
                runs.append({"wall_s": wall, "anyview_s": anyview_s, "metric_s": metric_s, "cpu_s": cpu_s,
                             "loadavg_1min_after": os.getloadavg()[0]})
    walls = sorted(r["wall_s"] for r in runs)
    result = {
        "engine": "pytorch",
        "torch": torch.__version__,
        "dtype": "float32" if args.precision == "fp32" else "bfloat16 autocast",
        "device": torch.cuda.get_device_name() if cuda else "cpu",
        "cpu": cpu_name(),
        "threads": torch.get_num_threads(),
        "frames": args.frames,
        "views": args.views,
        "height": H,
        "width": W,
        "parameters": n_params,
        "weights": weights,
        "warmup": args.warmup,
        "runs": runs,
        "forward_s": walls[len(walls) // 2],
        "forward_min_s": walls[0],
        "load_s": load_s,
        "peak_rss_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / (1024.0 * 1024.0),
        "peak_device_gb": torch.cuda.max_memory_allocated() / 1e9 if cuda else None,
        "outputs": {
            "depth_mean": float(out.depth.float().mean()),
            "pix_scale_mean": float(out.pix_scale.float().mean()) if "pix_scale" in out else None,
            "sky_mean": float(metric.sky.float().mean()),
            "finite": bool(torch.isfinite(out.depth).all() and torch.isfinite(metric.sky).all()),
        },
        "upstream": {
            "root": up["upstream_root"],
            "from_depth_anything_3": up["finder"].used,
            "utils3d": up["utils3d"],
            "xformers": "allowed" if args.allow_xformers else "blocked (plain PyTorch SwiGLU)",
        },
    }
    text = json.dumps(result, indent=1)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
