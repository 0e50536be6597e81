"""Reads a GGUF with the `gguf` Python package and prints what the converter tests compare:
tensor count, each tensor's type and dims, and a few metadata values. Exit 3 if gguf is missing."""
import json
import sys

try:
    import gguf
except ImportError:
    sys.exit(3)


def field_value(field):
    if hasattr(field, "contents"):
        return field.contents()
    part = field.parts[field.data[0]]
    return bytes(part).decode() if field.types[0] == gguf.GGUFValueType.STRING else part.tolist()


reader = gguf.GGUFReader(sys.argv[1])
out = {
    "n_tensors": len(reader.tensors),
    "tensors": {t.name: [t.tensor_type.name, [int(d) for d in t.shape]] for t in reader.tensors},
    "architecture": field_value(reader.fields["general.architecture"]),
    "embed_dim": int(field_value(reader.fields["drivingdepth.anyview.embed_dim"])),
}
print(json.dumps(out))
