"""The C++ .pth reader and writer against real torch.save / torch.load (Debian python3-torch).

Writes mmengine-like checkpoints (a throwaway `mmengine.logging.history_buffer.HistoryBuffer`
module on sys.path, numpy arrays and scalars, nested dicts, an AdamW state, schedulers, float16 /
bfloat16 / int64 / bool tensors, transposed and offset views, shared storages) in several
variants, and checks that `pth_dump dump` lists exactly what torch.load sees; that files written
by C++ load in Python with the same keys, order, dtypes, strides and values; that a Python file
read and re-written by C++ loads equal; and that broken files give one clear error line.

usage: /usr/bin/python3 test_pth_io.py <pth_dump>
"""
import collections
import os
import random
import subprocess
import sys
import tempfile
import textwrap
import zipfile

import numpy as np
import torch
from torch import nn

FAILURES = []


def fail(msg):
    FAILURES.append(msg)
    print("FAIL: " + msg)


# --- the throwaway mmengine module -------------------------------------------------------------

HISTORY_BUFFER = '''
import numpy as np


class HistoryBuffer:
    """Stand-in for mmengine.logging.history_buffer.HistoryBuffer (same attributes)."""

    def __init__(self, log_history=(), count_history=(), max_length=1000000):
        self.max_length = max_length
        self._log_history = np.array(log_history)
        self._count_history = np.array(count_history)
'''


def install_fake_mmengine(root):
    pkg = os.path.join(root, "mmengine", "logging")
    os.makedirs(pkg)
    open(os.path.join(root, "mmengine", "__init__.py"), "w").close()
    open(os.path.join(pkg, "__init__.py"), "w").close()
    with open(os.path.join(pkg, "history_buffer.py"), "w") as f:
        f.write(HISTORY_BUFFER)
    sys.path.insert(0, root)


# --- the listing both sides print ----------------------------------------------------------------

def esc(s):
    return "".join(chr(b) if 0x21 <= b <= 0x7E and b != 0x5C else "\\x%02x" % b for b in s.encode("utf-8"))


def checksum_u8(b):
    b = np.asarray(b, dtype=np.uint8).reshape(-1)
    n = b.shape[0]
    w = np.arange(n, dtype=np.uint64) * np.uint64(2654435761) + np.uint64(1)
    return int(np.sum(b.astype(np.uint64) * w, dtype=np.uint64))


def tensor_checksum(t):
    return checksum_u8(t.detach().contiguous().reshape(-1).view(torch.uint8).numpy())


def dims(d):
    return "[" + ",".join(str(int(x)) for x in d) + "]"


def key_text(k):
    if isinstance(k, str):
        return esc(k)
    if type(k) is int:
        return "#%d" % k
    return "?"


def listing(obj):
    lines, shares = [], {}

    def out(kind, path, rest=""):
        lines.append(kind + " " + (path or "/") + (" " + rest if rest != "" else ""))

    def walk(v, path):
        if isinstance(v, (np.ndarray, np.generic)):  # before float: np.float64 is a float
            a = np.asarray(v)  # (np.ascontiguousarray would make a 0-d array 1-d)
            out("numpy", path, "%s %s %d" % (a.dtype, dims(a.shape),
                                             checksum_u8(np.frombuffer(a.tobytes(order="C"), dtype=np.uint8))))
        elif v is None:
            out("none", path)
        elif isinstance(v, bool):
            out("bool", path, "True" if v else "False")
        elif isinstance(v, int):
            if -2 ** 63 <= v < 2 ** 63:
                out("int", path, str(v))
            else:
                bits = v.bit_length() if v >= 0 else (~v).bit_length()
                out("bigint", path, str((bits + 8) // 8))
        elif isinstance(v, float):
            out("float", path, "%.17g" % v)
        elif isinstance(v, str):
            out("str", path, esc(v))
        elif isinstance(v, (bytes, bytearray)):
            out("bytes", path, "%d %d" % (len(v), checksum_u8(np.frombuffer(bytes(v), dtype=np.uint8))))
        elif isinstance(v, torch.Tensor):
            sid = shares.setdefault(v.storage()._cdata, len(shares))
            out("tensor", path, "%s %s %s %d share%d %d" % (str(v.dtype)[6:], dims(v.shape), dims(v.stride()),
                                                           v.storage_offset(), sid, tensor_checksum(v)))
        elif isinstance(v, (list, tuple)):
            out("list" if isinstance(v, list) else "tuple", path, str(len(v)))
            for i, e in enumerate(v):
                walk(e, path + "/[%d]" % i)
        elif isinstance(v, dict):
            out("odict" if isinstance(v, collections.OrderedDict) else "dict", path, str(len(v)))
            for k, e in v.items():
                walk(e, path + "/" + key_text(k))
            for k, e in getattr(v, "__dict__", {}).items():
                walk(e, path + "/@" + key_text(k))
        else:
            out("object", path, type(v).__module__ + "." + type(v).__qualname__)
            for k, e in getattr(v, "__dict__", {}).items():
                walk(e, path + "/." + key_text(k))

    walk(obj, "")
    return lines


def expected_dump(path):
    """What pth_dump dump should print for `path`, from torch.load and zipfile."""
    obj = torch.load(path)
    names = zipfile.ZipFile(path).namelist()
    top = names[0].split("/")[0]
    storages = sum(1 for n in names if n.startswith(top + "/data/"))
    lines = ["archive " + top, "storages %d" % storages] + listing(obj)
    sd = None
    if isinstance(obj, dict):
        for key in ("state_dict", "model"):
            if isinstance(obj.get(key), dict):
                sd = obj[key]
                break
        if sd is None and obj and all(isinstance(v, torch.Tensor) for v in obj.values()):
            sd = obj
    if sd is None or not all(isinstance(v, torch.Tensor) for v in sd.values()):
        lines.append("nosd")
    else:
        lines += ["sd %s %s %s" % (esc(k), str(v.dtype)[6:], dims(v.shape)) for k, v in sd.items()]
        lines += ["sdstrip " + esc(k[len("module."):] if k.startswith("module.") else k) for k in sd]
    classes = ""
    if isinstance(obj, dict) and isinstance(obj.get("meta"), dict):
        classes = ",".join(obj["meta"].get("dataset_meta", {}).get("classes", ()))
    lines.append("classes " + classes)
    return lines


def run(tool, *args):
    return subprocess.run([tool] + list(args), capture_output=True, text=True, timeout=300)


def compare_dump(tool, path, label):
    want = expected_dump(path)
    r = run(tool, "dump", path)
    if r.returncode != 0:
        fail("%s: pth_dump dump failed: %s" % (label, r.stderr.strip()))
        return
    got = r.stdout.splitlines()
    for i, (g, w) in enumerate(zip(got, want)):
        if g != w:
            fail("%s: line %d differs\n  C++:    %s\n  Python: %s" % (label, i + 1, g[:300], w[:300]))
            return
    if len(got) != len(want):
        fail("%s: %d lines from C++, %d from Python" % (label, len(got), len(want)))
        return
    print("%s: %d lines agree" % (label, len(got)))


# --- realistic checkpoints ------------------------------------------------------------------------

class Net(nn.Module):
    def __init__(self):
        super().__init__()
        self.backbone = nn.Sequential(nn.Conv2d(3, 8, 3), nn.BatchNorm2d(8), nn.ReLU())
        self.head = nn.Linear(8, 5)

    def forward(self, x):
        return self.head(self.backbone(x).mean((2, 3)))


CONFIG_TEXT = textwrap.dedent('''\
    model = dict(type='FRNet', backbone=dict(type='FRNetBackbone', in_channels=16, point_in_channels=384),
                 decode_head=dict(type='FRHead', num_classes=17, ignore_index=16))  # nuScenes: café ✓
    optim_wrapper = dict(optimizer=dict(type='AdamW', lr=0.01, weight_decay=0.01))
    ''')


def make_checkpoint():
    from mmengine.logging.history_buffer import HistoryBuffer

    torch.manual_seed(0)
    model = Net()
    opt = torch.optim.AdamW(model.parameters(), lr=0.01)
    model(torch.randn(2, 3, 6, 6)).sum().backward()
    opt.step()
    sd = model.state_dict()  # an OrderedDict with _metadata
    base = torch.arange(24, dtype=torch.float32)
    sd["extra.half"] = torch.randn(3, 4).half()
    sd["extra.bf16"] = torch.randn(5).bfloat16()
    sd["extra.long"] = torch.arange(-5, 5)
    sd["extra.bool"] = torch.tensor([True, False, True])
    sd["extra.int8"] = torch.arange(-3, 3, dtype=torch.int8)
    sd["extra.double"] = torch.randn(2, 2, dtype=torch.float64)
    sd["extra.transposed"] = torch.randn(3, 5).t()
    sd["extra.offset"] = base[7:19]
    sd["extra.shared_a"] = base.view(4, 6)
    sd["extra.shared_b"] = base.view(6, 4)[1:5, 2:]
    sd["extra.empty"] = torch.zeros(0, 3)
    sd["extra.scalar"] = torch.tensor(2.5)
    meta = {
        "mmengine_version": "0.10.4",
        "time": "20240101_120000",
        "config": CONFIG_TEXT,
        "seed": 1234567,
        "exp_name": "frnet_1xb4_nus-seg",
        "epoch": 3,
        "iter": 1200,
        "lr": 0.1,
        "np_float": np.float64(0.25),
        "np_int": np.int64(-7),
        "np_f32": np.float32(1.5),
        "np_arr": np.arange(6, dtype=np.float32).reshape(2, 3),
        "np_fortran": np.asfortranarray(np.arange(6, dtype=np.int64).reshape(2, 3)),
        "np_bool": np.array([True, False]),
        "np_u8": np.arange(4, dtype=np.uint8),
        "np_empty": np.zeros((0, 2), dtype=np.float64),
        "bigint": 2 ** 70,
        "negint": -2 ** 40,
        "blob": b"\x00\xffabc\x80",
        "empty_bytes": b"",
        "nested": {"a": {"b": [1, 2.5, None, True, "x", (3, 4)]}, 7: "seven", -1: [], "t": ()},
        "dataset_meta": {"classes": ("car", "bicycle", "motorcycle", "truck"),
                         "palette": [[100, 150, 245], [100, 230, 245], [30, 60, 150], [80, 30, 180]],
                         "seg_label_mapping": {0: 19, 1: 0, 2: 1}},
        "ema_ref": sd["head.weight"],  # the same tensor object: pickled through the memo
    }
    message_hub = {
        "log_scalars": collections.OrderedDict([
            ("train/lr", HistoryBuffer([0.01, 0.009], [1, 1])),
            ("train/loss", HistoryBuffer([1.5, 1.2, 0.9], [1, 1, 1])),
        ]),
        "runtime_info": collections.OrderedDict([("epoch", 3), ("iter", 1200),
                                                 ("dataset_meta", meta["dataset_meta"])]),
        "resumed_keys": collections.OrderedDict([("epoch", False), ("iter", False)]),
    }
    schedulers = [{"T_max": 10, "eta_min": 0.0, "base_lrs": [0.01], "last_epoch": 3, "_step_count": 4,
                   "verbose": False, "_last_lr": [0.009]}]
    return {"meta": meta, "state_dict": sd, "message_hub": message_hub, "optimizer": opt.state_dict(),
            "param_schedulers": schedulers}, model


def repack(src, dst, top, drop=None, shrink=None, compression=zipfile.ZIP_STORED):
    """Copies a torch.save zip under a new top folder, optionally without or with a short record."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", compression=compression) as zout:
        for name in zin.namelist():
            rest = name.split("/", 1)[1]
            if rest == drop:
                continue
            data = zin.read(name)
            if rest == shrink:
                data = data[: len(data) // 2]
            zout.writestr(top + "/" + rest, data)


# --- the checks -----------------------------------------------------------------------------------

def check_reading(tool, tmp):
    ckpt, model = make_checkpoint()
    files = {}
    files["full"] = os.path.join(tmp, "epoch_3.pth")
    torch.save(ckpt, files["full"])
    files["protocol4"] = os.path.join(tmp, "proto4.pth")
    torch.save(ckpt, files["protocol4"], pickle_protocol=4)
    files["protocol5"] = os.path.join(tmp, "proto5.pth")
    torch.save(ckpt, files["protocol5"], pickle_protocol=5)
    files["ddp_model_key"] = os.path.join(tmp, "ddp.pth")
    ddp = collections.OrderedDict(("module." + k, v) for k, v in model.state_dict().items())
    torch.save({"meta": {"epoch": 1}, "model": ddp}, files["ddp_model_key"])
    files["bare"] = os.path.join(tmp, "bare.pth")
    torch.save(model.state_dict(), files["bare"])
    files["parameters"] = os.path.join(tmp, "params.pth")
    torch.save({"w": nn.Parameter(torch.randn(3, 2)), "sub": {"p": nn.Parameter(torch.ones(2), requires_grad=False)}},
               files["parameters"])
    files["other_top_folder"] = os.path.join(tmp, "renamed.pth")
    repack(files["full"], files["other_top_folder"], "some_other_folder")
    files["deflated"] = os.path.join(tmp, "deflated.pth")
    repack(files["full"], files["deflated"], "archive", compression=zipfile.ZIP_DEFLATED)
    for label, path in files.items():
        compare_dump(tool, path, label)
    return files, ckpt


def check_cpp_writes(tool, tmp):
    def fixed():
        sd = collections.OrderedDict()
        sd["lin.weight"] = torch.arange(12, dtype=torch.float32).reshape(4, 3) * 0.25 - 1.0
        sd["lin.bias"] = torch.arange(4, dtype=torch.float32) * 0.5
        sd["bn.weight"] = torch.ones(4)
        sd["bn.bias"] = torch.zeros(4)
        sd["bn.running_mean"] = torch.arange(4, dtype=torch.float32) * 0.125
        sd["bn.running_var"] = torch.ones(4) * 2
        sd["bn.num_batches_tracked"] = torch.tensor(7)
        return sd

    def varied():
        sd = fixed()
        sd["half"] = torch.arange(6, dtype=torch.float32).half().reshape(2, 3)
        sd["bf16"] = torch.arange(5, dtype=torch.float32).bfloat16() * 0.5
        sd["long"] = torch.arange(-3, 3)
        sd["bool"] = torch.arange(4) % 2 == 0
        sd["int8"] = torch.arange(-4, 4).to(torch.int8)
        sd["double"] = torch.arange(3, dtype=torch.float64) / 8
        sd["transposed"] = torch.arange(6, dtype=torch.float32).reshape(2, 3).t()
        sd["offset"] = torch.arange(10, dtype=torch.float32)[3:8]
        base = torch.arange(8, dtype=torch.float32)
        sd["shared_a"] = base.view(2, 4)
        sd["shared_b"] = base[2:6]
        sd["empty"] = torch.zeros(0, 3)
        sd["scalar"] = torch.tensor(3.5, dtype=torch.float32)
        return sd

    meta = {"epoch": 3, "lr": 0.001, "name": "limoe \u2713", "flag": True, "none": None, "neg": -123456789012,
            "blob": b"\x00\x01\xff\x80z", "dataset_meta": {"classes": ("car", "pedestrian")},
            "nested": {"a": [1, 2, 300000], 5: (-0.5,)}}

    class Small(nn.Module):
        def __init__(self):
            super().__init__()
            self.lin = nn.Linear(3, 4)
            self.bn = nn.BatchNorm1d(4)

    for cmd, ref, bare in (("write", fixed(), False), ("write-varied", varied(), False), ("write-bare", fixed(), True)):
        path = os.path.join(tmp, "cpp_%s.pth" % cmd)
        r = run(tool, cmd, path)
        if r.returncode != 0:
            fail("pth_dump %s failed: %s" % (cmd, r.stderr.strip()))
            continue
        got = torch.load(path)
        if bare:
            sd = got
        else:
            if type(got) is not dict or list(got) != ["state_dict", "meta"]:
                fail("%s: top level is %s %s" % (cmd, type(got).__name__, list(got) if isinstance(got, dict) else ""))
                continue
            sd = got["state_dict"]
            if got["meta"] != meta:
                fail("%s: meta %r != %r" % (cmd, got["meta"], meta))
        if type(sd) is not collections.OrderedDict:
            fail("%s: state dict is a %s, not an OrderedDict" % (cmd, type(sd).__name__))
        if list(sd) != list(ref):
            fail("%s: keys/order %s != %s" % (cmd, list(sd), list(ref)))
            continue
        for k, want in ref.items():
            t = sd[k]
            if (t.dtype != want.dtype or t.shape != want.shape or t.stride() != want.stride()
                    or t.storage_offset() != want.storage_offset() or not torch.equal(t, want) or t.requires_grad):
                fail("%s: %s is %s %s %s +%d, want %s %s %s +%d" % (cmd, k, t.dtype, tuple(t.shape), t.stride(),
                                                                    t.storage_offset(), want.dtype, tuple(want.shape),
                                                                    want.stride(), want.storage_offset()))
        if "shared_a" in sd and sd["shared_a"].storage().data_ptr() != sd["shared_b"].storage().data_ptr():
            fail("%s: shared_a and shared_b no longer share a storage" % cmd)
        if cmd != "write-varied":
            m = Small()
            m.load_state_dict(sd, strict=True)
            if not torch.equal(m.lin.weight.detach(), ref["lin.weight"]) or int(m.bn.num_batches_tracked) != 7:
                fail("%s: load_state_dict(strict=True) gave other values" % cmd)
        print("%s: torch.load agrees (%d tensors)" % (cmd, len(ref)))


def check_copy(tool, files, tmp):
    for label in ("full", "protocol5", "ddp_model_key", "bare", "parameters"):
        out = os.path.join(tmp, "copy_" + label + ".pth")
        r = run(tool, "copy", files[label], out)
        if r.returncode != 0:
            fail("copy %s failed: %s" % (label, r.stderr.strip()))
            continue
        a, b = torch.load(files[label]), torch.load(out)
        la, lb = listing(a), listing(b)
        if la != lb:
            diff = next(i for i, (x, y) in enumerate(zip(la + [""], lb + [""])) if x != y)
            fail("copy %s: line %d: %s != %s" % (label, diff, la[diff] if diff < len(la) else "",
                                                  lb[diff] if diff < len(lb) else ""))
            continue
        if label == "full":
            from mmengine.logging.history_buffer import HistoryBuffer
            hb = b["message_hub"]["log_scalars"]["train/loss"]
            if type(hb) is not HistoryBuffer or not np.array_equal(hb._log_history, [1.5, 1.2, 0.9]):
                fail("copy full: HistoryBuffer came back as %r" % (hb,))
            if b["state_dict"]._metadata != a["state_dict"]._metadata:
                fail("copy full: state_dict._metadata differs")
            if b["meta"]["ema_ref"] is not b["state_dict"]["head.weight"]:
                fail("copy full: the tensor shared through the memo is no longer one object")
            net = Net()
            sd = collections.OrderedDict((k, v) for k, v in b["state_dict"].items() if not k.startswith("extra."))
            net.load_state_dict(sd, strict=True)
        print("copy %s: torch.load of the C++ copy equals the original (%d lines)" % (label, len(la)))


def check_bad_files(tool, files, tmp):
    def expect_error(path, phrase, label):
        r = run(tool, "check", path)
        err = r.stderr.strip()
        if r.returncode != 1 or path not in err or phrase not in err or "Exception raised from" in err or "\n" in err:
            fail("%s: want exit 1 and one line naming %s with '%s'; got rc=%d %r" % (label, path, phrase, r.returncode,
                                                                                     err[:400]))
        else:
            print("%s: %s" % (label, err))

    with open(files["full"], "rb") as f:
        full = f.read()

    def put(name, data):
        p = os.path.join(tmp, name)
        with open(p, "wb") as f:
            f.write(data)
        return p

    expect_error(put("empty.pth", b""), "empty file", "empty")
    expect_error(put("text.pth", b"model = dict(type='FRNet')\n"), "not a PyTorch checkpoint", "not a zip")
    expect_error(put("half.pth", full[: len(full) // 2]), "not a readable torch.save zip archive", "truncated")
    expect_error(os.path.join(tmp, "missing.pth"), "not found", "missing")
    legacy = os.path.join(tmp, "legacy.pth")
    torch.save({"w": torch.ones(2)}, legacy, _use_new_zipfile_serialization=False)
    expect_error(legacy, "torch >= 1.6", "legacy format")
    nodata = os.path.join(tmp, "nodata.pth")
    repack(files["bare"], nodata, "archive", drop="data/0")
    expect_error(nodata, "storage record data/0 is missing", "storage missing")
    short = os.path.join(tmp, "short.pth")
    repack(files["bare"], short, "archive", shrink="data/0")
    expect_error(short, "holds", "storage too small")
    rnd = random.Random(5)
    expect_error(put("random.pth", bytes(rnd.randrange(256) for _ in range(5000))), "not a PyTorch checkpoint",
                 "random bytes")
    ts = os.path.join(tmp, "script.pt")
    torch.jit.save(torch.jit.script(nn.Linear(2, 2)), ts)
    expect_error(ts, "TorchScript", "TorchScript archive")
    # Every cut length and thousands of byte flips of a small real file, in memory, in one process.
    r = run(tool, "torture", files["ddp_model_key"])
    if r.returncode != 0:
        fail("torture: rc=%d %s" % (r.returncode, r.stderr.strip()[:400]))
    else:
        print(r.stdout.strip())


def main():
    tool = sys.argv[1]
    with tempfile.TemporaryDirectory() as tmp:
        install_fake_mmengine(os.path.join(tmp, "pylib"))
        files, _ = check_reading(tool, tmp)
        check_cpp_writes(tool, tmp)
        check_copy(tool, files, tmp)
        check_bad_files(tool, files, tmp)
    if FAILURES:
        print("%d failure(s)" % len(FAILURES))
        sys.exit(1)
    print("all .pth interop checks passed")


if __name__ == "__main__":
    main()
