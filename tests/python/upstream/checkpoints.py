"""Write a checkpoint shaped like one saved by mmengine's Runner.save_checkpoint, without mmengine.

Why: the C++ importer must read real upstream .pth files, whose pickle holds much more than the
state_dict: numpy scalars and arrays, a config text, a dataset_meta dict, mmengine HistoryBuffer
objects in 'message_hub', an optimizer state_dict (AdamW, + 'loss_scaler' for AMP runs), and
param-scheduler states (a collections.Counter for MultiStepLR, a reference to mmengine's
OneCycleParamScheduler._annealing_cos for OneCycleLR). mmengine is not installed, so a throwaway
package `mmengine` (logging/history_buffer.py, optim/scheduler/param_scheduler.py) is written to
a temp dir on sys.path at run time; the pickle then really references
mmengine.logging.history_buffer.HistoryBuffer, as upstream files do. Layout read in
open-mmlab/mmengine: mmengine/runner/runner.py (save_checkpoint), logging/history_buffer.py
(attributes max_length, _log_history, _count_history), logging/message_hub.py (state_dict =
log_scalars, runtime_info, resumed_keys), optim/scheduler/param_scheduler.py (state_dict = every
attribute except the optimizer).
"""
import os
import sys
import tempfile
import time
from collections import Counter, OrderedDict

import numpy as np
import torch

_STUB_HISTORY = '''"""Throwaway stand-in for mmengine.logging.history_buffer (pickle target only)."""
import numpy as np


class HistoryBuffer:
    _statistics_methods = dict()

    def __init__(self, log_history=(), count_history=(), max_length=1000000):
        self.max_length = max_length
        self._log_history = np.array(log_history)
        self._count_history = np.array(count_history)
'''

_STUB_SCHED = '''"""Throwaway stand-in for mmengine.optim.scheduler.param_scheduler (pickle target only)."""
import math


class OneCycleParamScheduler:
    @staticmethod
    def _annealing_cos(start, end, factor, weight=1):
        cos_out = math.cos(math.pi * factor) + 1
        return end + (start - end) / 2.0 * cos_out * weight
'''


def install_mmengine_stub() -> str:
    """Create (once) a temp package `mmengine` and put it first on sys.path; returns its root."""
    if "mmengine.logging.history_buffer" in sys.modules:
        return os.path.dirname(os.path.dirname(sys.modules["mmengine"].__file__))
    root = tempfile.mkdtemp(prefix="mmengine_stub_")
    files = {"mmengine/__init__.py": "__version__ = '0.9.0'\n", "mmengine/logging/__init__.py": "",
             "mmengine/logging/history_buffer.py": _STUB_HISTORY, "mmengine/optim/__init__.py": "",
             "mmengine/optim/scheduler/__init__.py": "",
             "mmengine/optim/scheduler/param_scheduler.py": _STUB_SCHED}
    for rel, text in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w") as f:
            f.write(text)
    sys.path.insert(0, root)
    import mmengine.logging.history_buffer  # noqa: F401
    import mmengine.optim.scheduler.param_scheduler  # noqa: F401
    return root


def _history(rng, n, lo, hi):
    from mmengine.logging.history_buffer import HistoryBuffer
    return HistoryBuffer(list(rng.uniform(lo, hi, n)), [1] * n)


def _adamw_state(model, rng, lr, n_state_params, steps):
    params = list(model.parameters())
    state = {}
    for i, p in enumerate(params[:n_state_params]):
        state[i] = {"step": torch.tensor(float(steps)),
                    "exp_avg": torch.from_numpy(rng.normal(0, 1e-3, p.shape).astype(np.float32)),
                    "exp_avg_sq": torch.from_numpy(rng.uniform(0, 1e-5, p.shape).astype(np.float32))}
    group = {"lr": lr, "betas": (0.9, 0.999), "eps": 1e-06, "weight_decay": 0.01, "amsgrad": False,
             "foreach": None, "maximize": False, "capturable": False, "initial_lr": lr,
             "params": list(range(len(params)))}
    return {"state": state, "param_groups": [group]}


def save_like_mmengine(path, model, dataset_meta: dict, cfg_text: str, *, experiment_name: str,
                       seed: int = 0, epoch: int = 36, it: int = 0, schedule: str = "multistep",
                       amp: bool = False, mmengine_version: str = "0.9.0",
                       mmdet3d_version: str = "1.4.0", ddp_prefix: bool = False,
                       n_optimizer_state_params: int = 12, extra_state=None) -> OrderedDict:
    """Write `path` and return the state_dict that was stored (keys possibly 'module.'-prefixed).

    The optimizer state covers only the first n_optimizer_state_params parameters (a real run has
    all of them; the structure is the same and the files stay small)."""
    install_mmengine_stub()
    from mmengine.optim.scheduler.param_scheduler import OneCycleParamScheduler
    rng = np.random.default_rng(seed + 12345)
    sd = model.state_dict() if extra_state is None else extra_state
    state_dict = OrderedDict((("module." + k) if ddp_prefix else k, v.detach().cpu().clone())
                             for k, v in sd.items())
    lr = 0.008 if schedule == "multistep" else 0.01
    meta = {
        "epoch": np.int64(epoch) if schedule == "multistep" else 0,
        "iter": it,
        "cfg": cfg_text,
        "seed": np.int64(seed),
        "experiment_name": experiment_name,
        "time": time.strftime("%Y%m%d_%H%M%S", time.gmtime(1700000000 + seed)),
        "mmengine_version": mmengine_version,
        "mmdet3d_version": mmdet3d_version,
        "dataset_meta": dataset_meta,
        "hook_msgs": {"last_ckpt": f"work_dirs/{experiment_name}/epoch_{epoch}.pth"},
    }
    scalars = OrderedDict()
    for name, lo, hi in (("train/lr", 1e-5, lr), ("train/loss", 0.2, 0.8), ("train/loss_ce", 0.1, 0.5),
                         ("train/grad_norm", 0.5, 5.0), ("train/time", 0.3, 0.6), ("train/data_time", 0.0, 0.05),
                         ("val/miou", 0.6, 0.7)):
        scalars[name] = _history(rng, 50, lo, hi)
    runtime = OrderedDict(cfg=cfg_text, seed=np.int64(seed), experiment_name=experiment_name,
                          mmengine_version=mmengine_version, dataset_meta=dataset_meta,
                          epoch=epoch, iter=it, max_epochs=epoch, max_iters=it,
                          last_ckpt=meta["hook_msgs"]["last_ckpt"],
                          best_score=np.float64(rng.uniform(0.6, 0.7)),
                          best_ckpt=f"work_dirs/{experiment_name}/best_miou_epoch_{epoch}.pth")
    resumed = OrderedDict((k, True) for k in list(scalars) + list(runtime))
    resumed["val/miou"] = False
    del scalars["val/miou"]
    optimizer = _adamw_state(model, rng, lr, n_optimizer_state_params, max(it, 1))
    if amp:
        optimizer["loss_scaler"] = {"scale": 65536.0, "growth_factor": 2.0, "backoff_factor": 0.5,
                                    "growth_interval": 2000, "_growth_tracker": 731}
    if schedule == "multistep":
        schedulers = [{"param_name": "lr", "begin": 0, "end": epoch, "by_epoch": True,
                       "base_values": [lr], "last_step": epoch, "_global_step": epoch - 1,
                       "verbose": False, "_get_value_called_within_step": False,
                       "_last_value": [lr * 0.01], "milestones": Counter([24, 32]), "gamma": 0.1}]
    else:
        total = max(it, 1)
        schedulers = [{"param_name": "lr", "begin": 0, "end": total, "by_epoch": False,
                       "base_values": [lr / 25], "last_step": total, "_global_step": total - 1,
                       "verbose": False, "_get_value_called_within_step": False,
                       "_last_value": [lr / 25 / 100], "eta_max": [lr], "div_factor": 25,
                       "final_div_factor": 100, "total_steps": total, "three_phase": False,
                       "anneal_func": OneCycleParamScheduler._annealing_cos,
                       "_schedule_phases": [
                           {"end_step": float(0.2 * total) - 1, "start_lr": "initial_lr", "end_lr": "max_lr"},
                           {"end_step": total - 1, "start_lr": "max_lr", "end_lr": "min_lr"}]}]
    ckpt = {"meta": meta, "state_dict": state_dict,
            "message_hub": {"log_scalars": scalars, "runtime_info": runtime, "resumed_keys": resumed},
            "optimizer": optimizer, "param_schedulers": schedulers}
    torch.save(ckpt, path)
    return state_dict


def dataset_meta(dataset: str) -> dict:
    """mmdet3d Seg3DDataset-style metainfo (classes, label mapping as dict AND np.ndarray, ...)."""
    if dataset == "semantickitti":
        classes = ["car", "bicycle", "motorcycle", "truck", "bus", "person", "bicyclist", "motorcyclist",
                   "road", "parking", "sidewalk", "other-ground", "building", "fence", "vegetation",
                   "trunck", "terrian", "pole", "traffic-sign"]
        raw = {0: 19, 1: 19, 10: 0, 11: 1, 13: 4, 15: 2, 16: 4, 18: 3, 20: 4, 30: 5, 31: 6, 32: 7, 40: 8,
               44: 9, 48: 10, 49: 11, 50: 12, 51: 13, 52: 19, 60: 8, 70: 14, 71: 15, 72: 16, 80: 17,
               81: 18, 99: 19, 252: 0, 253: 6, 254: 5, 255: 7, 256: 4, 257: 4, 258: 3, 259: 4}
        max_label, ignore = 259, 19
    else:
        classes = ["barrier", "bicycle", "bus", "car", "construction_vehicle", "motorcycle", "pedestrian",
                   "traffic_cone", "trailer", "truck", "driveable_surface", "other_flat", "sidewalk",
                   "terrain", "manmade", "vegetation"]
        ids = [16, 16, 6, 6, 6, 16, 6, 16, 16, 0, 16, 16, 7, 16, 1, 2, 2, 3, 4, 16, 16, 5, 8, 9, 10, 11,
               12, 13, 14, 16, 15, 16]
        raw = dict(enumerate(ids))
        max_label, ignore = 31, 16
    mapping = np.zeros(max_label + 1, dtype=np.int64)
    for k, v in raw.items():
        mapping[k] = v
    n = len(classes)
    return {"classes": classes, "seg_label_mapping": mapping, "max_label": max_label,
            "ignore_index": ignore, "label_mapping": {i: i for i in range(n)},
            "label2cat": {i: c for i, c in enumerate(classes)},
            "seg_valid_class_ids": tuple(range(n)), "seg_all_class_ids": tuple(range(n)),
            "palette": [[int(x) for x in np.random.default_rng(i).integers(0, 255, 3)] for i in range(n)]}
