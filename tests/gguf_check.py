#!/usr/bin/env python3
"""Cross-checks our GGUF files against the reference Python `gguf` package (used by llama.cpp).

  gguf_check.py FILE EXPECT.json   read FILE with gguf.GGUFReader and compare it with EXPECT.json
  gguf_check.py --write OUT        write OUT with gguf.GGUFWriter, for the C++ side to read

EXPECT.json: {"alignment": 32, "data_offset": N,
              "tensors": [{"name": s, "type": ggml_type_id, "ne": [...], "n_bytes": N, "fnv1a": "hex"}],
              "kv": {"key": {"type": gguf_value_type_id, "value": v, "elem_type": id (arrays only)}}}
Exit status 0 when everything matches; otherwise each mismatch is printed to stderr.
"""
import json
import math
import sys

import numpy as np
import gguf


def fnv1a(data: bytes) -> str:
    h = 0xcbf29ce484222325
    for b in data:
        h = ((h ^ b) * 0x100000001b3) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


def same(a, b) -> bool:
    if isinstance(a, float) or isinstance(b, float):
        return math.isclose(float(a), float(b), rel_tol=1e-6, abs_tol=1e-30)
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    return a == b


def check(path: str, expect_path: str) -> int:
    with open(expect_path) as f:
        want = json.load(f)
    r = gguf.GGUFReader(path)
    errors = []
    if r.alignment != want["alignment"]:
        errors.append(f"alignment {r.alignment} != {want['alignment']}")
    if r.data_offset != want["data_offset"]:
        errors.append(f"data_offset {r.data_offset} != {want['data_offset']}")

    tensors = want["tensors"]
    if len(r.tensors) != len(tensors):
        errors.append(f"{len(r.tensors)} tensors, expected {len(tensors)}")
    for got, exp in zip(r.tensors, tensors):
        name = exp["name"]
        if got.name != name:
            errors.append(f"tensor name {got.name!r} != {name!r}")
        if int(got.tensor_type) != exp["type"]:
            errors.append(f"{name}: type {int(got.tensor_type)} != {exp['type']}")
        if [int(x) for x in got.shape] != exp["ne"]:
            errors.append(f"{name}: shape {list(got.shape)} != {exp['ne']}")
        if int(got.n_bytes) != exp["n_bytes"]:
            errors.append(f"{name}: n_bytes {got.n_bytes} != {exp['n_bytes']}")
        h = fnv1a(np.ascontiguousarray(got.data).tobytes())
        if h != exp["fnv1a"]:
            errors.append(f"{name}: data checksum {h} != {exp['fnv1a']}")

    for key, exp in want["kv"].items():
        field = r.get_field(key)
        if field is None:
            errors.append(f"key {key!r} missing")
            continue
        if int(field.types[0]) != exp["type"]:
            errors.append(f"{key}: type {int(field.types[0])} != {exp['type']}")
        if "elem_type" in exp and (len(field.types) < 2 or int(field.types[1]) != exp["elem_type"]):
            errors.append(f"{key}: element type {[int(t) for t in field.types[1:]]} != {exp['elem_type']}")
        value = field.contents()
        if not same(value, exp["value"]):
            errors.append(f"{key}: value {value!r} != {exp['value']!r}")

    for e in errors:
        print(f"gguf_check: {path}: {e}", file=sys.stderr)
    if not errors:
        print(f"gguf_check: OK ({len(r.tensors)} tensors, {len(want['kv'])} keys checked)")
    return 1 if errors else 0


def write(out: str) -> int:
    w = gguf.GGUFWriter(out, "pytest")
    w.add_uint32("py.u32", 7)
    w.add_float32("py.f32", 0.25)
    w.add_string("py.str", "hi")
    w.add_bool("py.bool", True)
    w.add_array("py.ints", [1, 2, 3])
    w.add_array("py.strs", ["a", "bc"])
    w.add_tensor("py.f32", np.arange(12, dtype=np.float32).reshape(3, 4))
    w.add_tensor("py.f16", np.ones((2, 8), dtype=np.float16))
    q8 = np.arange(2 * 34, dtype=np.uint8).reshape(2, 34)  # two Q8_0 blocks, raw bytes
    w.add_tensor("py.q8", q8, raw_dtype=gguf.GGMLQuantizationType.Q8_0)
    w.write_header_to_file()
    w.write_kv_data_to_file()
    w.write_tensors_to_file()
    w.close()
    return 0


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--write":
        sys.exit(write(sys.argv[2]))
    if len(sys.argv) == 3:
        sys.exit(check(sys.argv[1], sys.argv[2]))
    print(__doc__, file=sys.stderr)
    sys.exit(2)
