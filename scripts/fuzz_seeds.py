#!/usr/bin/env python3
"""Seed corpus of one fuzz target (fuzz/README.md): prefixes of the real fixture files and small
synthetic files, written into OUT (a scratch folder; nothing is copied into the repository).

usage: fuzz_seeds.py TARGET OUT   (fixtures from $LIMOE_FIXTURES_DIR, default /work/shared/fixtures
                                   or ../shared/fixtures beside the project)
The checkpoint and .pth seeds need /usr/bin/python3 with torch (scripts/fuzz.sh uses that one).
"""
import glob
import io
import os
import struct
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TABLES = ["sample", "sample_data", "calibrated_sensor", "ego_pose", "sensor", "scene", "lidarseg", "category"]


def fixtures_dir():
    d = os.environ.get("LIMOE_FIXTURES_DIR") or os.path.join(ROOT, "..", "shared", "fixtures")
    if not os.path.isdir(d):
        print(f"fuzz_seeds: no fixtures at {d}: synthetic seeds only", file=sys.stderr)
        return None
    return d


def fixture_files(pattern):
    d = fixtures_dir()
    return sorted(glob.glob(os.path.join(d, "**", pattern), recursive=True)) if d else []


def head(path, n):
    with open(path, "rb") as f:
        return f.read(n)


def floats(*values):
    return struct.pack(f"<{len(values)}f", *values)


def seeds_kitti_bin():
    out = {f"fixture_{i}": head(p, 64 * 20) for i, p in enumerate(fixture_files("*.bin"))
           if "label" not in p}
    out.update(empty=b"", one=floats(1, 2, 3, 0.5), short=b"\0" * 15, nuscenes=floats(1, 2, 3, 10, 0),
               nan=floats(1, float("nan"), 3, 0.5), far=floats(1e6, 0, 0, 0.5), flt_max=floats(3.4e38, 0, 0, 0))
    return out


def seeds_label():
    out = {f"fixture_{i}": head(p, 256) for i, p in enumerate(fixture_files("*.label"))}
    out.update(empty=b"", one=struct.pack("<I", 0x00010028), odd=b"\x01\x02\x03", bytes=bytes(range(32)))
    return out


def seeds_kitti_calib():
    out = {f"fixture_{i}": head(p, 1 << 16) for i, p in enumerate(fixture_files("calib.txt") +
                                                                  fixture_files("000008.txt"))}
    row = " ".join(["1.0"] * 12)
    out.update(odometry="".join(f"P{i}: {row}\n" for i in range(4)) + f"Tr: {row}\n",
               object="".join(f"P{i}: {row}\n" for i in range(4)) + "R0_rect: " + " ".join(["1"] * 9) +
               f"\nTr_velo_to_cam: {row}\nTr_imu_to_velo: {row}\n",
               short="P0: 1 2 3\n", empty="")
    return {k: v.encode() if isinstance(v, str) else v for k, v in out.items()}


def seeds_nuscenes_tables():
    out = {}
    for version in sorted({os.path.dirname(p) for p in fixture_files("sample_data.json")}):
        parts = []
        for t in TABLES:
            p = os.path.join(version, t + ".json")
            parts.append(head(p, 1 << 20) if os.path.exists(p) else b"")
        out[f"fixture_{os.path.basename(version)}"] = b"\0".join(parts)
    out.update(empty=b"", arrays=b"\0".join([b"[]"] * 5), broken=b"[{\"token\": 1}]")
    return out


def seeds_config():
    out = {f"repo_{os.path.basename(p)}": head(p, 1 << 16)
           for p in sorted(glob.glob(os.path.join(ROOT, "configs", "**", "*.json"), recursive=True))[:40]}
    out.update(empty=b"", obj=b"{}", nested=b'{"model": {"backbone": {"width": 0.5}}, "train": {"lr": 1e-3}}',
               dup=b'{"a": 1, "a": 2}', big=b'{"lr": 1e999}', base=b'{"_base_": ["missing.json"]}')
    return out


def seeds_checkpoint():
    import torch  # /usr/bin/python3

    class Ckpt(torch.nn.Module):
        # The fields stages/engine/checkpoint.cc writes, as attributes of a scripted module.
        def __init__(self):
            super().__init__()
            self.format = 1
            self.step = 3
            self.epoch = 0
            self.config = '{"train": {}}'
            self.model = {"w": torch.zeros(2, 3), "b": torch.ones(3)}
            self.register_buffer("optimizer", torch.zeros(4, dtype=torch.uint8))
            self.scheduler = "{}"
            self.extra = "{}"
            self.torch_rng = [torch.zeros(8, dtype=torch.uint8)]
            self.register_buffer("rng_state", torch.arange(4, dtype=torch.int64))
            self.data_seed = 7

        def forward(self):
            return self.step

    buf = io.BytesIO()
    torch.jit.save(torch.jit.script(Ckpt()), buf)
    payload = buf.getvalue()
    return {"archive_wrapped": b"\x01" + payload, "archive_raw_header": b"\x00LIMOECKP" + b"\0" * 24,
            "empty": b"", "zip_only": b"\x00PK\x03\x04"}


def seeds_pth():
    import torch

    out = {}
    for name, obj in {"state_dict": {"state_dict": {"conv.weight": torch.zeros(2, 3), "bn.num_batches_tracked":
                                                    torch.tensor(5)}, "meta": {"epoch": 3, "dataset_meta": {"classes": ["car", "road"]}}},
                      "plain": {"w": torch.arange(6, dtype=torch.float64).view(2, 3)},
                      "list": [1, 2.5, "x", (1, 2), None, True]}.items():
        buf = io.BytesIO()
        torch.save(obj, buf)
        out[name] = buf.getvalue()
    out.update(empty=b"", zip_only=b"PK\x03\x04")
    return out


def main():
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    target, out_dir = sys.argv[1].removeprefix("fuzz_"), sys.argv[2]
    maker = globals().get("seeds_" + target)
    if maker is None:
        sys.exit(f"fuzz_seeds: unknown target {sys.argv[1]}")
    os.makedirs(out_dir, exist_ok=True)
    seeds = maker()
    for name, data in seeds.items():
        with open(os.path.join(out_dir, name), "wb") as f:
            f.write(data)
    print(f"fuzz_seeds: {len(seeds)} seeds for fuzz_{target} in {out_dir}")


if __name__ == "__main__":
    main()
