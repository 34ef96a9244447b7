#!/usr/bin/env python3
"""Read a LiMoE-cpp checkpoint (.ckpt) in plain PyTorch: the model's state dict, the config and the
training state, with no LiMoE code. The format (docs/interop.md, "Our checkpoint format"): a 32-byte
header -- b"LIMOECKP", uint32 version, uint32 0, uint64 payload length, uint64 FNV-1a-64 of the
payload (word-wise, see checksum()), all little-endian -- then the payload, a TorchScript archive (torch::serialize) whose
attributes are `model` (dict name -> tensor, our module names), `config` (JSON text), `step`,
`epoch`, `extra` (JSON text, e.g. extra["stage"]), `scheduler`, `optimizer`, `torch_rng`, ...

    import limoe_checkpoint
    ckpt = limoe_checkpoint.read("work_dirs/run/checkpoints/last.ckpt")
    ckpt["model"]            # OrderedDict of tensors (our names; `convert --to` gives upstream's)
    ckpt["config"]["model"]  # the resolved config

As a script: `limoe_checkpoint.py FILE.ckpt [--save state_dict.pth]` prints a summary and can write
the state dict for torch.load.
"""
import collections
import io
import json
import struct
import sys

import torch

MAGIC = b"LIMOECKP"
HEADER = 32


def checksum(data: bytes) -> int:
    """FNV-1a-64 over little-endian 8-byte words, then the tail bytes (stages/engine/checkpoint.cc)."""
    h, prime, mask = 0xCBF29CE484222325, 0x100000001B3, 0xFFFFFFFFFFFFFFFF
    n8 = len(data) // 8 * 8
    for (w,) in struct.iter_unpack("<Q", data[:n8]):
        h = ((h ^ w) * prime) & mask
    for b in data[n8:]:
        h = ((h ^ b) * prime) & mask
    return h


def read(path: str, verify: bool = True) -> dict:
    with open(path, "rb") as f:
        raw = f.read()
    if raw[:8] != MAGIC:
        raise ValueError(f"{path}: not a LiMoE checkpoint (bad magic)")
    if len(raw) < HEADER:
        raise ValueError(f"{path}: truncated checkpoint ({len(raw)} bytes)")
    version, _, length, stored = struct.unpack("<IIQQ", raw[8:HEADER])
    payload = raw[HEADER:]
    if len(payload) != length:
        raise ValueError(f"{path}: truncated checkpoint (payload {len(payload)} of {length} bytes)")
    # The word loop runs at ~2 M words/s in Python: verified by default up to 64 MiB (the zip
    # records inside carry their own CRC-32 either way).
    if verify and len(payload) < (64 << 20) and checksum(payload) != stored:
        raise ValueError(f"{path}: corrupt checkpoint (checksum mismatch)")
    archive = torch.jit.load(io.BytesIO(payload), map_location="cpu")
    model = getattr(archive, "model")
    return {
        "version": version,
        "model": collections.OrderedDict((k, v) for k, v in model.items()),
        "config": json.loads(getattr(archive, "config")),
        "extra": json.loads(getattr(archive, "extra")),
        "step": int(getattr(archive, "step")),
        "epoch": int(getattr(archive, "epoch")),
    }


def main(argv):
    if not argv or argv[0] in ("-h", "--help"):
        print(__doc__)
        return 0
    ck = read(argv[0])
    n = sum(v.numel() for v in ck["model"].values())
    print(f"{argv[0]}: format {ck['version']}, stage {ck['extra'].get('stage', '?')}, step {ck['step']}, "
          f"{len(ck['model'])} tensors, {n:,} values")
    if "--save" in argv:
        out = argv[argv.index("--save") + 1]
        torch.save(ck["model"], out)
        print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
