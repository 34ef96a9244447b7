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


def fixture_points(n=48):
    """(name, rows) of the first n points of every real fixture scan: [x, y, z, intensity, ring] rows,
    ring 0..31 made up for the KITTI ones (their files have none), nuScenes' own 5th column kept."""
    out = []
    for i, p in enumerate(fixture_files("*.bin")):
        if "label" in p or "lidarseg" in p:
            continue
        per = 5 if p.endswith(".pcd.bin") else 4
        raw = head(p, 4 * per * n)
        vals = struct.unpack(f"<{len(raw) // 4}f", raw[: len(raw) // 4 * 4])
        rows = [list(vals[k:k + per]) for k in range(0, len(vals) - per + 1, per)]
        rows = [r if per == 5 else r + [float(j % 32)] for j, r in enumerate(rows)]
        out.append((f"fixture_{i}", rows))
    return out


def pcd_file(rows, cols, data="ascii", types=None):
    names = ["x", "y", "z", "intensity", "ring"][:cols]
    types = types or ["F 4"] * min(cols, 4) + ["U 2"] * (cols == 5)
    head_lines = ["# .PCD v0.7 - Point Cloud Data file format", "VERSION 0.7", "FIELDS " + " ".join(names),
                  "SIZE " + " ".join(t.split()[1] for t in types), "TYPE " + " ".join(t.split()[0] for t in types),
                  "COUNT " + " ".join(["1"] * cols), f"WIDTH {len(rows)}", "HEIGHT 1", "VIEWPOINT 0 0 0 1 0 0 0",
                  f"POINTS {len(rows)}", f"DATA {data}"]
    text = ("\n".join(head_lines) + "\n").encode()
    if data == "ascii":
        return text + "".join(" ".join(repr(v) if k < 4 else str(int(v)) for k, v in enumerate(r[:cols])) + "\n"
                              for r in rows).encode()
    fmt = {"F 4": "f", "F 8": "d", "U 2": "H", "U 1": "B", "I 4": "i"}
    return text + b"".join(struct.pack("<" + "".join(fmt[t] for t in types),
                                       *[v if fmt[t] in "fd" else int(v) for v, t in zip(r, types)]) for r in rows)


def seeds_pcd():
    out = {}
    for name, rows in fixture_points():
        out[name + "_ascii"] = pcd_file(rows, 4)
        out[name + "_binary"] = pcd_file(rows, 5, "binary")
        out[name + "_binary_xyz_f8"] = pcd_file(rows, 3, "binary", ["F 8"] * 3)
    out.update(empty=b"", header_only=pcd_file([], 3), compressed=pcd_file([[1, 2, 3]], 3, "binary_compressed"),
               nan=pcd_file([[1, float("nan"), 3]], 3), far=pcd_file([[1e6, 0, 0]], 3, "binary"),
               huge_count=pcd_file([[1, 2, 3]], 3, "binary").replace(b"POINTS 1", b"POINTS 4611686018427387904")
               .replace(b"WIDTH 1", b"WIDTH 4611686018427387904"))
    return out


def ply_file(rows, cols, fmt="ascii", before=0):
    props = [("float", "x"), ("float", "y"), ("float", "z"), ("float", "intensity"), ("ushort", "ring")][:cols]
    lines = ["ply", f"format {fmt} 1.0", "comment fuzz seed"]
    if before:
        lines += [f"element extra {before}", "property uchar a"]
    lines += [f"element vertex {len(rows)}"] + [f"property {t} {n}" for t, n in props]
    lines += ["element face 1", "property list uchar int vertex_indices", "end_header"]
    text = ("\n".join(lines) + "\n").encode()
    if fmt == "ascii":
        return text + "".join("7\n" for _ in range(before)).encode() + "".join(
            " ".join(repr(v) if k < 4 else str(int(v)) for k, v in enumerate(r[:cols])) + "\n" for r in rows).encode()
    order = "<" if fmt == "binary_little_endian" else ">"
    code = "".join("f" if t == "float" else "H" for t, _ in props)
    return text + bytes(before) + b"".join(struct.pack(order + code, *[v if c == "f" else int(v) for v, c in zip(r, code)])
                                           for r in rows)


def seeds_ply():
    out = {}
    for name, rows in fixture_points():
        out[name + "_ascii"] = ply_file(rows, 4, "ascii", before=2)
        out[name + "_le"] = ply_file(rows, 5, "binary_little_endian")
        out[name + "_be"] = ply_file(rows, 3, "binary_big_endian", before=3)
    out.update(empty=b"", magic=b"ply\n", no_vertex=b"ply\nformat ascii 1.0\nend_header\n",
               far=ply_file([[0, 0, 3.4e38]], 3, "binary_little_endian"),
               huge_count=ply_file([[1, 2, 3]], 3).replace(b"element vertex 1", b"element vertex 9223372036854775807"))
    return out


def npy_file(rows, cols, dtype="<f4", fortran=False, shape=None):
    shape = shape if shape is not None else f"({len(rows)}, {cols})"
    header = f"{{'descr': '{dtype}', 'fortran_order': {fortran}, 'shape': {shape}, }}"
    header += " " * ((64 - (10 + len(header) + 1) % 64) % 64) + "\n"
    vals = [r[j] for j in range(cols) for r in rows] if fortran else [v for r in rows for v in r[:cols]]
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header.encode() + struct.pack(
        dtype[0] + dtype[1:].replace("f4", "f").replace("f8", "d") * len(vals), *vals)


def seeds_npy():
    out = {}
    for name, rows in fixture_points():
        out[name + "_f4"] = npy_file(rows, 4)
        out[name + "_f8_be_fortran"] = npy_file(rows, 5, ">f8", fortran=True)
        out[name + "_xyz"] = npy_file(rows, 3)
    out.update(empty=b"", magic=b"\x93NUMPY\x01\x00\x00\x00", zero_points=npy_file([], 3),
               far=npy_file([[1e6, 0, 0]], 3, "<f8"), overflow_shape=npy_file([], 5, shape="(3689348814741910324, 5)"),
               int_dtype=npy_file([], 3, "<i4"))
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
    # Up to three files joined by NUL (fuzz/fuzz_config.cc): config.json, base_a.json, base_b.json.
    out = {f"repo_{os.path.basename(p)}": head(p, 1 << 16)
           for p in sorted(glob.glob(os.path.join(ROOT, "configs", "**", "*.json"), recursive=True))[:40]}
    out.update(empty=b"", obj=b"{}", nested=b'{"model": {"backbone": {"width": 0.5}}, "train": {"lr": 1e-3}}',
               dup=b'{"a": 1, "a": 2}', big=b'{"lr": 1e999}', base=b'{"_base_": ["missing.json"]}',
               chain=b'{"_base_": "base_a.json", "lr": 2}\0{"_base_": ["base_b.json"], "model": {"w": 1}}\0'
                     b'{"model": {"w": 0, "d": [1, 2]}, "_delete_": false}',
               diamond=b'{"_base_": ["base_a.json", "base_b.json"]}\0{"_base_": "base_b.json", "a": 1}\0{"b": {"c": 1}}',
               cycle=b'{"_base_": "base_a.json"}\0{"_base_": "base_b.json"}\0{"_base_": "config.json"}',
               self_cycle=b'{"_base_": ["config.json"]}',
               cycle_by_other_name=b'{"_base_": "./sub/../base_a.json"}\0{"_base_": "./config.json"}',
               base_error=b'{"_base_": "base_a.json"}\0{"x": 1e999}\0',
               base_not_object=b'{"_base_": ["base_a.json", 3]}\0[1, 2]')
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
