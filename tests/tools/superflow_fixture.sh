#!/usr/bin/env bash
# Stage 1 in the SuperFlow paradigm on the real nuScenes demo key frame (docs/fixtures.md §1.3):
# v1.0 tables are written from the fixture's calibration (ego pose at each camera's time solved
# from lidar2cam, as tests/limoe/data/test_nuscenes_reader.cc does), the data files are symlinks,
# then `limoe_train pretrain` runs two steps of a tiny net from the nuScenes SuperFlow config.
# The fixture is one key frame without sweeps, neighbours or class masks, so the run uses SLIC
# superpixels with the temporal weight 0, its dense cloud is the key sweep alone, and the log must
# say so (sweeps_used 0).
# usage: superflow_fixture.sh LIMOE_TRAIN FIXTURES_DIR CONFIG SCRATCH
set -eu
tool=$1 fx=$2 cfg=$3 out=$4
[ -d "$fx/mmdet3d/demo/data/nuscenes" ] || { echo "SKIPPED: no fixtures at $fx"; exit 77; }
rm -rf "$out"
mkdir -p "$out"
/usr/bin/python3 - "$fx" "$out/nus" <<'PY'
import json, math, os, sys
fx, root = sys.argv[1], sys.argv[2]
calib = json.load(open(os.path.join(fx, "mmdet3d/derived/nuscenes_demo_ca9a282c_calib.json")))

def mul(a, b):
    return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]

def inv(m):  # rigid: [R t] -> [R^T, -R^T t]
    r = [[m[j][i] for j in range(3)] for i in range(3)]
    t = [-sum(r[i][k] * m[k][3] for k in range(3)) for i in range(3)]
    return [r[0] + [t[0]], r[1] + [t[1]], r[2] + [t[2]], [0, 0, 0, 1]]

def pose(m):  # translation + [w, x, y, z] of a rotation matrix (Shepperd)
    tr = m[0][0] + m[1][1] + m[2][2]
    if tr > 0:
        s = 2 * math.sqrt(tr + 1)
        q = [s / 4, (m[2][1] - m[1][2]) / s, (m[0][2] - m[2][0]) / s, (m[1][0] - m[0][1]) / s]
    else:
        i = max(range(3), key=lambda k: m[k][k])
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2 * math.sqrt(1 + m[i][i] - m[j][j] - m[k][k])
        q = [0.0] * 4
        q[0] = (m[k][j] - m[j][k]) / s
        q[1 + i] = s / 4
        q[1 + j] = (m[j][i] + m[i][j]) / s
        q[1 + k] = (m[k][i] + m[i][k]) / s
    n = math.sqrt(sum(x * x for x in q))
    return {"translation": [m[0][3], m[1][3], m[2][3]], "rotation": [x / n for x in q]}

tables = os.path.join(root, "v1.0-mini")
os.makedirs(tables)
L, El = calib["lidar"]["lidar2ego"], calib["ego2global_at_lidar_time"]
sensor, cs, ego, sd = [], [], [], []

def add(channel, modality, to_ego, ego_pose, intrinsic, src, w, h):
    sensor.append({"token": "s_" + channel, "channel": channel, "modality": modality})
    cs.append(dict(token="cs_" + channel, sensor_token="s_" + channel, camera_intrinsic=intrinsic, **pose(to_ego)))
    ego.append(dict(token="ep_" + channel, timestamp=0, **pose(ego_pose)))
    rel = "samples/%s/%s" % (channel, os.path.basename(src))
    os.makedirs(os.path.dirname(os.path.join(root, rel)), exist_ok=True)
    os.symlink(os.path.realpath(src), os.path.join(root, rel))
    sd.append({"token": "sd_" + channel, "sample_token": "ca9a282c", "ego_pose_token": "ep_" + channel,
               "calibrated_sensor_token": "cs_" + channel, "filename": rel, "fileformat": "x", "width": w,
               "height": h, "timestamp": 0, "is_key_frame": True, "prev": "", "next": ""})

add("LIDAR_TOP", "lidar", L, El, [],
    os.path.join(fx, "mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin"), 0, 0)
for name, c in calib["cameras"].items():
    C = c["cam2ego"]
    Ec = mul(mul(mul(El, L), inv(c["lidar2cam"])), inv(C))  # lidar2cam = inv(C) inv(Ec) El L
    add(name, "camera", C, Ec, c["cam2img"], os.path.join(fx, "mmdet3d/derived", c["img_path"]), 1600, 900)
for name, rows in [("sensor", sensor), ("calibrated_sensor", cs), ("ego_pose", ego), ("sample_data", sd),
                   ("sample", [{"token": "ca9a282c", "timestamp": 0, "scene_token": "x", "prev": "", "next": ""}])]:
    json.dump(rows, open(os.path.join(tables, name + ".json"), "w"))
PY
log=$("$tool" --threads 2 pretrain -c "$cfg" -w "$out/run" \
  --set data.train.root="$out/nus" --set data.train.version=v1.0-mini --set 'data.train.split=""' \
  --set data.val=null \
  --set 'model.image_encoder={"type": "small_cnn", "width": 0.25, "blocks": 1, "feature_dim": 32}' \
  --set model.backbone.width=0.125 --set 'model.backbone.encoder_blocks=[1,1,1,1]' \
  --set 'model.backbone.decoder_blocks=[1,1,1,1]' \
  --set pretrain.superflow.superpixels=slic --set pretrain.superflow.weights.temporal=0 \
  --set 'pretrain.superpixel_cache=""' \
  --set train.max_steps=2 --set train.batch_size=1 --set train.num_workers=1 --set train.log_every=1 2>&1) || {
  echo "$log"; echo "pretrain failed"; exit 1; }
metrics="$out/run/metrics.jsonl"
[ -f "$metrics" ] || { echo "$log"; echo "no $metrics"; exit 1; }
grep -q '"loss_d2s"' "$metrics" || { cat "$metrics"; echo "metrics lack loss_d2s"; exit 1; }
grep -q '"sweeps_used": *0' "$metrics" || { cat "$metrics"; echo "metrics lack sweeps_used 0"; exit 1; }
grep -q "no earlier LiDAR sweep found" <<<"$log" || { echo "$log"; echo "the log does not say the sweeps are missing"; exit 1; }
[ -f "$out/run/checkpoints/last.ckpt" ] || { echo "$log"; echo "no checkpoint"; exit 1; }
echo "superflow on the nuScenes fixture: ok"
