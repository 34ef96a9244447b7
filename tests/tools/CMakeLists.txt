# Tool tests: run the real limoe_train binary and check exit codes and messages.
set(CHECK ${CMAKE_CURRENT_SOURCE_DIR}/check_output.sh)
set(SCRATCH ${PROJECT_BINARY_DIR}/test_scratch/tools)
set(FX ${LIMOE_FIXTURES_DIR})

# limoe_tool_test(name ok|fail "text" args...): limoe_train args... must succeed/fail and print text.
# A test whose arguments name a file under the fixtures folder is not run without that folder.
function(limoe_tool_test name expect text)
  add_test(NAME tool.${name} COMMAND bash ${CHECK} ${expect} "${text}" -- $<TARGET_FILE:limoe_train> ${ARGN})
  set_tests_properties(tool.${name} PROPERTIES TIMEOUT 300)
  if(NOT LIMOE_HAVE_FIXTURES AND "${ARGN}" MATCHES "${FX}")
    set_tests_properties(tool.${name} PROPERTIES DISABLED TRUE)
  endif()
endfunction()

limoe_tool_test(version ok "blas OpenBLAS" --version)
limoe_tool_test(help ok "Subcommands" --help)
limoe_tool_test(unknown_subcommand fail "no-such-command" no-such-command)
foreach(sub generate inspect demo info corrupt)
  limoe_tool_test(help_${sub} ok "--help" ${sub} --help)
endforeach()
limoe_tool_test(help_bench_data ok "--scans" bench data --help)

# Every subcommand's --help (those above and in the blocks below have theirs there), and for each
# training stage and export: a config (or checkpoint) that is not one, a missing file and an
# unknown key, each a non-zero exit naming the file and the key.
foreach(sub models bench export pretrain-2d pretrain probe finetune convert plot config)
  limoe_tool_test(help_${sub} ok "--help" ${sub} --help)
endforeach()
set(STAGE_CONFIG_pretrain-2d pretrain-2d_smallcnn_tiny_synthetic.json)
set(STAGE_KEY_pretrain-2d model.no_such_key)
set(STAGE_CONFIG_pretrain pretrain_minkunet34-tiny_slidr-tiny_synthetic.json)
set(STAGE_KEY_pretrain pretrain.no_such_key)
set(STAGE_CONFIG_probe probe_minkunet34-tiny_linear-tiny_synthetic.json)
set(STAGE_KEY_probe train.no_such_key)
set(STAGE_CONFIG_finetune probe_minkunet34-tiny_linear-tiny_synthetic.json)
set(STAGE_KEY_finetune train.no_such_key)
foreach(sub pretrain-2d pretrain probe finetune)
  limoe_tool_test(${sub}_missing_config fail "${SCRATCH}/no_such.json: config file not found"
    ${sub} -c ${SCRATCH}/no_such.json -w ${SCRATCH}/stage_errors/${sub}_missing)
  limoe_tool_test(${sub}_not_json fail "README.md: invalid JSON"
    ${sub} -c ${PROJECT_SOURCE_DIR}/README.md -w ${SCRATCH}/stage_errors/${sub}_not_json)
  limoe_tool_test(${sub}_unknown_key fail "${STAGE_KEY_${sub}}: unknown key"
    ${sub} -c ${PROJECT_SOURCE_DIR}/configs/${STAGE_CONFIG_${sub}} --set ${STAGE_KEY_${sub}}=1
    -w ${SCRATCH}/stage_errors/${sub}_key)
endforeach()
limoe_tool_test(export_missing_checkpoint fail "no/such.ckpt: no such checkpoint file or folder"
  export --checkpoint ${SCRATCH}/no/such.ckpt --out ${SCRATCH}/stage_errors/model.pt)
limoe_tool_test(export_not_checkpoint fail "README.md: not a LiMoE checkpoint"
  export --checkpoint ${PROJECT_SOURCE_DIR}/README.md --out ${SCRATCH}/stage_errors/model.pt)
# config: a nested _base_ resolved (the SMS voxel net's backbone from the tiny MinkUNet base), an
# override applied, a missing file named.
limoe_tool_test(config_resolves ok "\"stem_channels\": 32" config ${PROJECT_SOURCE_DIR}/configs/sms_frnet-minkunet34-spvcnn34-tiny_moe-tiny-1pct_synthetic.json)
limoe_tool_test(config_override ok "\"max_steps\": 7" config
  ${PROJECT_SOURCE_DIR}/configs/sms_frnet-minkunet34-spvcnn34-tiny_moe-tiny-1pct_synthetic.json --set train.max_steps=7)
limoe_tool_test(config_missing fail "no_such.json: config file not found" config ${SCRATCH}/no_such.json)
limoe_tool_test(convert_unknown_format fail "unknown format \"nope\""
  convert --from nope -i ${SCRATCH}/no_such.pth -o ${SCRATCH}/stage_errors/x.ckpt)

# generate -> inspect round trip (small), and JSON output with the synthetic label map found by
# the dataset.json manifest.
limoe_tool_test(generate ok "wrote 2 nuscenes-like scans" generate --out ${SCRATCH}/gen --scans 2 --seed 1)
limoe_tool_test(inspect_generated ok "\"scans\": 2" inspect ${SCRATCH}/gen --json)
set_tests_properties(tool.inspect_generated PROPERTIES DEPENDS tool.generate)
limoe_tool_test(generate_nuscenes ok "nuscenes layout" generate --out ${SCRATCH}/gen_nus --scans 2 --layout nuscenes --cameras 2)
limoe_tool_test(inspect_generated_nuscenes ok "CAM_FRONT" inspect ${SCRATCH}/gen_nus)
set_tests_properties(tool.inspect_generated_nuscenes PROPERTIES DEPENDS tool.generate_nuscenes)

# real fixtures
limoe_tool_test(inspect_kitti_fixture ok "\"points\": 373751" inspect ${FX}/squeezesegv3/sample_data --label-dir velodyne --cameras none --json)
limoe_tool_test(inspect_scan_file ok "34688" inspect ${FX}/mmdet3d/demo/data/nuscenes/n015-2018-07-24-11-22-45+0800__LIDAR_TOP__1532402927647951.pcd.bin)

# bad input: clear message naming the path, non-zero exit
limoe_tool_test(inspect_missing fail "no/such/folder" inspect ${SCRATCH}/no/such/folder)
limoe_tool_test(inspect_no_calib fail "calib.txt" inspect ${FX}/squeezesegv3/sample_data --label-dir velodyne)
limoe_tool_test(generate_bad_preset fail "moon-like" generate --out ${SCRATCH}/bad --preset moon-like --scans 1)
limoe_tool_test(generate_bad_layout fail "--layout" generate --out ${SCRATCH}/bad2 --layout zip --scans 1)

# corrupt: the 24 settings listed; a real corrupted copy of the SemanticKITTI fixture (2 settings)
limoe_tool_test(corrupt_list ok "cross_sensor" corrupt --list)
limoe_tool_test(corrupt_fixture ok "beam_missing/light" corrupt --input ${FX}/squeezesegv3/sample_data --sequences 00
  --label-dir velodyne --output ${SCRATCH}/corrupt --corruptions beam_missing crosstalk --severities light --max-scans 1)
limoe_tool_test(corrupt_bad_name fail "no_such" corrupt --input ${FX}/squeezesegv3/sample_data --sequences 00
  --label-dir velodyne --output ${SCRATCH}/corrupt2 --corruptions no_such)

# models: paper-size counts of docs/architecture.md section 6, tiny configs, every net of a stage config
limoe_tool_test(models_paper ok "37,927,968" models)
limoe_tool_test(models_tiny ok "minkunet34-tiny.json" models --tiny)
limoe_tool_test(models_sms_config ok "model.nets.range.backbone" models --config ${PROJECT_SOURCE_DIR}/configs/sms_frnet-minkunet34-spvcnn34_moe-100e-1pct_nuscenes.json)
limoe_tool_test(models_json ok "\"parameters\": 10027829" models --json)
limoe_tool_test(models_missing_config fail "no_such.json" models --config ${SCRATCH}/no_such.json)
limoe_tool_test(models_bad_key fail "model.backbone.widht" models --config ${PROJECT_SOURCE_DIR}/configs/_base_/models/minkunet34-tiny.json --set model.backbone.widht=2)

# --- eval and infer ---
# A tiny probe trained 2 steps on a generated set, then eval (table + JSON), errors, a corrupted
# copy evaluated with --robustness, infer with PLY and BEV pictures, and a nuScenes-C copy.
foreach(sub eval infer)
  limoe_tool_test(help_${sub} ok "--checkpoint" ${sub} --help)
endforeach()
set(EVD ${SCRATCH}/eval)
limoe_tool_test(eval_generate ok "wrote 2" generate --out ${EVD}/data --scans 2 --seed 3 --azimuth-steps 240 --cameras 1)
limoe_tool_test(eval_train ok "miou" probe --config ${PROJECT_SOURCE_DIR}/configs/probe_minkunet34-tiny_linear-tiny_synthetic.json
  --work-dir ${EVD}/probe --resume auto --quiet --set init_from=null --set data.train.root=${EVD}/data
  --set data.val.root=${EVD}/data --set train.max_steps=2 --set train.num_workers=0)
set_tests_properties(tool.eval_train PROPERTIES DEPENDS tool.eval_generate)
limoe_tool_test(eval_probe ok "mIoU" eval --checkpoint ${EVD}/probe --data ${EVD}/data --out ${EVD}/eval.json --force --confusion -q)
add_test(NAME tool.eval_json COMMAND grep -q "\"per_class\"" ${EVD}/eval.json)
limoe_tool_test(eval_default_data ok "from the checkpoint's config" eval --checkpoint ${EVD}/probe -q)
limoe_tool_test(eval_missing_checkpoint fail "no/such.ckpt" eval --checkpoint ${EVD}/no/such.ckpt --data ${EVD}/data)
limoe_tool_test(eval_wrong_classes fail "19 classes" eval --checkpoint ${EVD}/probe --data ${FX}/squeezesegv3/sample_data
  --label-dir velodyne -q)
limoe_tool_test(eval_bad_split fail "--split" eval --checkpoint ${EVD}/probe --data ${EVD}/data --split nope -q)
limoe_tool_test(eval_corrupt ok "crosstalk/heavy" corrupt --input ${EVD}/data --sequences all --output ${EVD}/corrupt
  --corruptions beam_missing crosstalk --benchmark nuscenes-c)
limoe_tool_test(eval_robustness ok "mCE" eval --checkpoint ${EVD}/probe --robustness ${EVD}/corrupt --out ${EVD}/robust.json --force -q)
limoe_tool_test(infer_folder ok "_error.png" infer --checkpoint ${EVD}/probe --input ${EVD}/data/sequences/00/velodyne
  --out ${EVD}/infer --ply --bev --bev-range 40)
limoe_tool_test(infer_missing fail "no_such.bin" infer --checkpoint ${EVD}/probe --input ${EVD}/no_such.bin --out ${EVD}/infer2)
limoe_tool_test(eval_generate_nuscenes ok "nuscenes layout" generate --out ${EVD}/nus --scans 2 --layout nuscenes
  --azimuth-steps 240 --cameras 1)
limoe_tool_test(eval_corrupt_nuscenes ok "beam_missing/light" corrupt --input ${EVD}/nus --output ${EVD}/nus_c
  --corruptions beam_missing --severities light)
limoe_tool_test(eval_read_nuscenes_c ok "\"scans\": 2" inspect ${EVD}/nus_c/beam_missing/light --cameras none --json)
set_tests_properties(tool.eval_probe tool.eval_default_data tool.eval_wrong_classes tool.eval_bad_split tool.eval_corrupt tool.infer_folder
  tool.infer_missing PROPERTIES DEPENDS tool.eval_train)
set_tests_properties(tool.eval_json PROPERTIES DEPENDS tool.eval_probe)

# --precision bf16 (stages/eval/precision.h): runs on this AVX512_BF16 machine; refused with one
# message naming the reason when LIMOE_ISA forces a tile ISA without the bf16 kernels (the same
# message family as on a CPU without AVX512_BF16); an unknown precision is a usage error.
limoe_tool_test(eval_bf16 ok "precision bf16" eval --checkpoint ${EVD}/probe --data ${EVD}/data --precision bf16 -q)
limoe_tool_test(eval_bf16_refused fail "eval: bf16 inference needs" eval --checkpoint ${EVD}/probe --data ${EVD}/data
  --precision bf16 -q)
limoe_tool_test(infer_bf16_refused fail "infer: bf16 inference needs" infer --checkpoint ${EVD}/probe
  --input ${EVD}/data/sequences/00/velodyne --out ${SCRATCH}/infer_bf16_refused --precision bf16)
limoe_tool_test(export_bf16_refused fail "export: bf16 inference needs" export --checkpoint ${EVD}/probe
  --out ${SCRATCH}/bf16_refused.pt --precision bf16)
limoe_tool_test(eval_precision_unknown fail "--precision" eval --checkpoint ${EVD}/probe --precision fp16 -q)
set_tests_properties(tool.eval_bf16 tool.eval_bf16_refused tool.infer_bf16_refused tool.export_bf16_refused
  PROPERTIES DEPENDS tool.eval_train)
set_tests_properties(tool.eval_bf16_refused tool.infer_bf16_refused tool.export_bf16_refused
  PROPERTIES ENVIRONMENT LIMOE_ISA=avx2)
set_tests_properties(tool.eval_robustness PROPERTIES DEPENDS tool.eval_corrupt)
set_tests_properties(tool.eval_corrupt_nuscenes PROPERTIES DEPENDS tool.eval_generate_nuscenes)
set_tests_properties(tool.eval_read_nuscenes_c PROPERTIES DEPENDS tool.eval_corrupt_nuscenes)
limoe_tool_test(eval_robustness_nuscenes ok "beam_missing" eval --checkpoint ${EVD}/probe --robustness ${EVD}/nus_c -q)
set_tests_properties(tool.eval_robustness_nuscenes PROPERTIES DEPENDS "tool.eval_corrupt_nuscenes;tool.eval_train")

# --- mixture and demo ---
# The whole pipeline at smoke size (demo --quick: generate, pretrain-2d, stage 1 x3, CML x3, probes,
# fine-tunes, SMS) and its files; then the cml / sms / analyze subcommands on its runs.
foreach(sub cml sms analyze)
  limoe_tool_test(help_${sub} ok "--config" ${sub} --help)
endforeach()
set(DEMO ${SCRATCH}/demo)
add_test(NAME tool.demo_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${DEMO} ${SCRATCH}/cml_cli ${SCRATCH}/sms_cli)
set_tests_properties(tool.demo_clean PROPERTIES FIXTURES_SETUP demo_clean)
limoe_tool_test(demo_quick ok "| + SMS |" --threads 2 demo --quick --quiet --out ${DEMO})
set_tests_properties(tool.demo_quick PROPERTIES FIXTURES_SETUP demo_quick FIXTURES_REQUIRED demo_clean)
add_test(NAME tool.demo_quick_files COMMAND ls ${DEMO}/results.md ${DEMO}/results.json
  ${DEMO}/runs/pretrain2d/checkpoints/last.ckpt ${DEMO}/runs/pretrain_frnet/checkpoints/last.ckpt
  ${DEMO}/runs/cml_minkunet34/checkpoints/last.ckpt ${DEMO}/runs/cml_minkunet34/loadings/cml_beam.csv
  ${DEMO}/runs/sms/checkpoints/last.ckpt ${DEMO}/runs/sms/eval.json ${DEMO}/model.pt ${DEMO}/runs/sms/loadings/sms_class.png)
limoe_tool_test(demo_other_args fail "other arguments" demo --quick --seed 7 --out ${DEMO})
limoe_tool_test(cml_cli ok "last.ckpt" --threads 2 cml -c ${DEMO}/runs/cml_minkunet34/config.json -w ${SCRATCH}/cml_cli
  --set train.max_steps=1)
limoe_tool_test(sms_cli ok "\"miou\"" --threads 2 sms -c ${DEMO}/runs/sms/config.json -w ${SCRATCH}/sms_cli -q
  --set train.max_steps=1)
limoe_tool_test(analyze_cml ok "[analyze] wrote" --threads 2 analyze --run ${DEMO}/runs/cml_minkunet34 --max-scans 2
  --out ${SCRATCH}/analyze)
# analyze --similarity on the demo's stage-1, CML and SMS runs (values: stages_tests "[similarity]")
limoe_tool_test(analyze_similarity ok "camera centre" --threads 2 analyze --similarity
  --checkpoint ${DEMO}/runs/pretrain_minkunet34 --checkpoint ${DEMO}/runs/cml_minkunet34 --checkpoint ${DEMO}/runs/sms
  --image-encoder ${DEMO}/runs/pretrain_minkunet34 --input ${DEMO}/data/val --out ${SCRATCH}/similarity)
add_test(NAME tool.analyze_similarity_files COMMAND ls ${SCRATCH}/similarity/similarity.json ${SCRATCH}/similarity/similarity.md
  ${SCRATCH}/similarity/1-pretrain-minkunet34_bev.png ${SCRATCH}/similarity/1-pretrain-minkunet34_range.png
  ${SCRATCH}/similarity/1-pretrain-minkunet34_image_image_2.png ${SCRATCH}/similarity/2-cml-voxel-minkunet34_image_image_2.png
  ${SCRATCH}/similarity/3-sms-range-frnet_bev.png ${SCRATCH}/similarity/3-sms-point-spvcnn34_range.png)
set_tests_properties(tool.analyze_similarity_files PROPERTIES DEPENDS tool.analyze_similarity)
limoe_tool_test(analyze_similarity_pretrain_2d fail "a pretrain-2d checkpoint is an image encoder" analyze --similarity
  --checkpoint ${DEMO}/runs/pretrain2d --input ${DEMO}/data/val --out ${SCRATCH}/similarity_bad)
limoe_tool_test(analyze_similarity_scan_file_images fail "has no camera images" analyze --similarity
  --checkpoint ${DEMO}/runs/pretrain_minkunet34 --image-encoder ${DEMO}/runs/pretrain_minkunet34
  --input ${DEMO}/data/val/sequences/00/velodyne/000000.bin --out ${SCRATCH}/similarity_bad)
foreach(t demo_quick_files demo_other_args cml_cli sms_cli analyze_cml analyze_similarity analyze_similarity_files
        analyze_similarity_pretrain_2d analyze_similarity_scan_file_images)
  set_tests_properties(tool.${t} PROPERTIES FIXTURES_REQUIRED demo_quick)
endforeach()
limoe_tool_test(cml_bad_key fail "cml.no_such_key" cml -c ${PROJECT_SOURCE_DIR}/configs/cml_minkunet34-tiny_moe-tiny_synthetic.json
  -w ${SCRATCH}/cml_bad --set cml.no_such_key=1)
limoe_tool_test(sms_bad_key fail "model.moe.stratgy" sms -c ${PROJECT_SOURCE_DIR}/configs/sms_frnet-minkunet34-spvcnn34-tiny_moe-tiny-1pct_synthetic.json
  -w ${SCRATCH}/sms_bad --set model.moe.stratgy=\"add\")

# --- reliability (docs/reliability.md): outputs never replace inputs, numeric options, one error
# path, config values, faults of a training run. Each message names the file, key or argument.
set(REL ${SCRATCH}/reliability)
set(PROBE_CFG ${PROJECT_SOURCE_DIR}/configs/probe_minkunet34-tiny_linear-tiny_synthetic.json)
# 1. outputs never replace inputs (the tiny probe of the eval tests is the input checkpoint)
limoe_tool_test(out_export_over_checkpoint fail "--out ${EVD}/probe/checkpoints/last.ckpt: is the input file given by --checkpoint"
  export --checkpoint ${EVD}/probe --out ${EVD}/probe/checkpoints/last.ckpt)
add_test(NAME tool.out_copy_checkpoint COMMAND ${CMAKE_COMMAND} -E copy ${EVD}/probe/checkpoints/last.ckpt ${REL}/other.ckpt)
limoe_tool_test(out_export_over_other_checkpoint fail "is a training checkpoint; outputs never replace checkpoints"
  export --checkpoint ${EVD}/probe --out ${REL}/other.ckpt --force)
limoe_tool_test(out_export_ok ok "exported" export --checkpoint ${EVD}/probe --out ${REL}/model.pt --force)
limoe_tool_test(out_export_exists fail "--out ${REL}/model.pt: the file exists; add --force"
  export --checkpoint ${EVD}/probe --out ${REL}/model.pt)
limoe_tool_test(out_eval_over_checkpoint fail "given by --checkpoint"
  eval --checkpoint ${EVD}/probe --data ${EVD}/data --out ${EVD}/probe/checkpoints/last.ckpt -q)
limoe_tool_test(out_eval_inside_data fail "--out ${EVD}/data/eval.json: is the input folder (or inside it) given by --data"
  eval --checkpoint ${EVD}/probe --data ${EVD}/data --out ${EVD}/data/eval.json -q)
limoe_tool_test(out_eval_exists fail "--out ${EVD}/eval.json: the file exists; add --force"
  eval --checkpoint ${EVD}/probe --data ${EVD}/data --out ${EVD}/eval.json -q)
limoe_tool_test(out_infer_over_input fail "given by --input"
  infer --checkpoint ${EVD}/probe --input ${EVD}/data/sequences/00/velodyne --out ${EVD}/data/sequences/00/velodyne)
limoe_tool_test(out_infer_over_labels fail "given by --input (its labels/ folder)"
  infer --checkpoint ${EVD}/probe --input ${EVD}/data/sequences/00/velodyne --out ${EVD}/data/sequences/00/labels)
limoe_tool_test(out_infer_beside_scan fail "given by --input (the folder of the scan)"
  infer --checkpoint ${EVD}/probe --input ${EVD}/data/sequences/00/velodyne/000000.bin --out ${EVD}/data/sequences/00/velodyne)
limoe_tool_test(out_infer_foreign fail "--out ${EVD}/probe: the folder is not empty and is not an earlier output of limoe_train infer"
  infer --checkpoint ${EVD}/probe --input ${EVD}/data/sequences/00/velodyne --out ${EVD}/probe)
limoe_tool_test(out_corrupt_into_input fail "--output ${EVD}/data/c: is the input folder (or inside it) given by --input"
  corrupt --input ${EVD}/data --sequences all --output ${EVD}/data/c --corruptions fog)
limoe_tool_test(out_corrupt_foreign fail "no corruptions.json in it"
  corrupt --input ${EVD}/data --sequences all --output ${EVD}/probe --corruptions fog)
limoe_tool_test(out_generate_foreign fail "--out ${EVD}/probe: the folder is not empty and is not an earlier `limoe_train generate` output"
  generate --out ${EVD}/probe --scans 1)
limoe_tool_test(out_bench_foreign fail "--out ${EVD}/probe: the folder is not empty"
  bench data --out ${EVD}/probe --scans 1)
set_tests_properties(tool.out_export_over_checkpoint tool.out_copy_checkpoint tool.out_export_ok tool.out_eval_over_checkpoint
  tool.out_eval_inside_data tool.out_infer_over_input tool.out_infer_over_labels tool.out_infer_beside_scan
  tool.out_infer_foreign tool.out_corrupt_into_input tool.out_corrupt_foreign tool.out_generate_foreign tool.out_bench_foreign
  PROPERTIES DEPENDS tool.eval_train)
set_tests_properties(tool.out_export_over_other_checkpoint PROPERTIES DEPENDS tool.out_copy_checkpoint)
set_tests_properties(tool.out_export_exists PROPERTIES DEPENDS tool.out_export_ok)
set_tests_properties(tool.out_eval_exists PROPERTIES DEPENDS tool.eval_probe)
# generate over an earlier generate output replaces it whole (3 scans, then 1: inspect sees 1)
limoe_tool_test(out_generate_first ok "wrote 3" generate --out ${REL}/gen --scans 3 --azimuth-steps 240 --cameras 0)
limoe_tool_test(out_generate_replace ok "replacing the earlier generate output" generate --out ${REL}/gen --scans 1
  --azimuth-steps 240 --cameras 0)
limoe_tool_test(out_generate_replaced ok "\"scans\": 1" inspect ${REL}/gen --cameras none --json)
set_tests_properties(tool.out_generate_replace PROPERTIES DEPENDS tool.out_generate_first)
set_tests_properties(tool.out_generate_replaced PROPERTIES DEPENDS tool.out_generate_replace)

# 2. numeric options: ranges, 64-bit overflow, floats for integers, non-finite numbers (usage errors: exit 2)
limoe_tool_test(threads_too_many exit:2 "--threads: Value 100000 not in range" --threads 100000 info)
limoe_tool_test(threads_negative exit:2 "--threads" --threads=-1 info)
limoe_tool_test(threads_clamped ok "cores; using" --threads 4096 info)
limoe_tool_test(workers_overflow exit:2 "--workers" corrupt --list --workers 99999999999999999999)
limoe_tool_test(max_scans_overflow exit:2 "--max-scans: the integer 99999999999999999999 does not fit in 64 bits"
  eval --checkpoint x --max-scans 99999999999999999999)
limoe_tool_test(scans_float exit:2 "--scans" generate --out ${REL}/x --scans 2.5)
limoe_tool_test(seed_negative exit:2 "--seed: expected a non-negative integer" generate --out ${REL}/x --seed=-1)
limoe_tool_test(bev_resolution_zero exit:2 "--bev-resolution" infer -c x -i y -o z --bev-resolution 0)
limoe_tool_test(bev_range_nan exit:2 "--bev-range" infer -c x -i y -o z --bev-range nan)
limoe_tool_test(bev_too_large fail "--bev-range 10000.000000 / --bev-resolution 0.001000"
  infer --checkpoint ${EVD}/probe --input ${EVD}/data/sequences/00/velodyne --out ${REL}/bev --bev --bev-range 10000 --bev-resolution 0.001)
set_tests_properties(tool.bev_too_large PROPERTIES DEPENDS tool.eval_train)
limoe_tool_test(nproc_huge exit:2 "--nproc" pretrain -c x --nproc 100000)

# 3. one error path: "limoe_train <subcommand>: <message>", exit 1 (usage: 2); no C++ backtrace
limoe_tool_test(error_prefix exit:1 "limoe_train eval: ${EVD}/no/such.ckpt" eval --checkpoint ${EVD}/no/such.ckpt)
limoe_tool_test(error_usage exit:2 "limoe_train generate: --out is required" generate)
limoe_tool_test(error_nested_prefix exit:1 "limoe_train bench data: --out ${EVD}/probe" bench data --out ${EVD}/probe --scans 1)
set_tests_properties(tool.error_nested_prefix PROPERTIES DEPENDS tool.eval_train)
add_test(NAME tool.error_no_backtrace COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/no_backtrace.sh $<TARGET_FILE:limoe_train>
  ${EVD}/probe ${REL}/no_backtrace)
set_tests_properties(tool.error_no_backtrace PROPERTIES DEPENDS tool.eval_train)

# 4. config values (files under tests/tools/configs/)
set(BADCFG ${CMAKE_CURRENT_SOURCE_DIR}/configs)
limoe_tool_test(config_lr_overflow fail "lr_overflow.json: optimizer.lr: the number 1e999 is too large for a double"
  models --config ${BADCFG}/lr_overflow.json)
limoe_tool_test(config_set_overflow fail "--set optimizer.lr=1e999: the number 1e999 is too large"
  probe --config ${PROBE_CFG} --set optimizer.lr=1e999 -w ${REL}/cfg)
limoe_tool_test(config_duplicate_key fail "duplicate_key.json: model.backbone.width: the key \"width\" is given twice"
  models --config ${BADCFG}/duplicate_key.json)
limoe_tool_test(config_float_batch fail "train.batch_size: expected an integer, got 2.5"
  probe --config ${PROBE_CFG} --set train.batch_size=2.5 -w ${REL}/cfg)
limoe_tool_test(config_workers_overflow fail "train.num_workers: the integer 99999999999 is outside"
  probe --config ${PROBE_CFG} --set train.num_workers=99999999999 -w ${REL}/cfg)
limoe_tool_test(config_unknown_expert fail "model.use_experts: \"nope\" is not defined in model.experts (defined there:"
  cml -c ${PROJECT_SOURCE_DIR}/configs/cml_minkunet34-tiny_moe-tiny_synthetic.json -w ${REL}/cfg
  --set "model.use_experts=[\"nope\",\"range\"]")
limoe_tool_test(config_percent_no_batch fail "fewer than one batch of 2 (train.batch_size 2 x 1 rank(s)); allowed: train.batch_size <= 1"
  probe --config ${PROBE_CFG} -w ${REL}/percent --quiet --set init_from=null --set data.train.root=${EVD}/data
  --set data.val=null --set data.train.percent=1 --set train.num_workers=0)
set_tests_properties(tool.config_percent_no_batch PROPERTIES DEPENDS tool.eval_train)

# 4b. values that would reach a kernel are refused where they enter (docs/reliability.md section 7)
limoe_tool_test(input_num_classes fail "model.num_classes: 5 does not match the 15 classes of data.train's label map"
  probe --config ${PROBE_CFG} -w ${REL}/classes --quiet --set init_from=null --set data.train.root=${EVD}/data
  --set data.val=null --set model.num_classes=5 --set train.num_workers=0)
limoe_tool_test(input_in_channels fail "probe_minkunet34-tiny_linear-tiny_synthetic.json: model.backbone.in_channels is 7 but data.train.sweeps = 0 gives 4 point columns"
  probe --config ${PROBE_CFG} -w ${REL}/channels --quiet --set init_from=null --set data.train.root=${EVD}/data
  --set data.val=null --set model.backbone.in_channels=7 --set train.num_workers=0 --set train.max_steps=1)
limoe_tool_test(input_voxel_size_tiny fail "model.backbone.voxel.size: the points span"
  probe --config ${PROBE_CFG} -w ${REL}/voxel --quiet --set init_from=null --set data.train.root=${EVD}/data
  --set data.val=null "--set" "model.backbone.voxel.size=[0.0001,0.0001,0.0001]" --set train.num_workers=0 --set train.max_steps=1)
limoe_tool_test(input_range_width_huge fail "model.backbone.range.width: expected 1 to 16384 columns, got 1000000"
  models --config ${PROJECT_SOURCE_DIR}/configs/_base_/models/frnet.json --set model.backbone.range.width=1000000)
limoe_tool_test(input_range_width_zero fail "model.backbone.range.width: expected 1 to 16384 columns, got 0"
  models --config ${PROJECT_SOURCE_DIR}/configs/_base_/models/frnet.json --set model.backbone.range.width=0)
# scans with FLT_MAX / 1e6 m / NaN coordinates and an empty scan given to infer: tool.error_no_backtrace
limoe_tool_test(input_range_width_negative fail "model.backbone.range.width: expected 1 to 16384 columns, got -5"
  models --config ${PROJECT_SOURCE_DIR}/configs/_base_/models/frnet.json --set model.backbone.range.width=-5)
# inputs that were accepted without a word or reached a kernel (tests/tools/bad_input_tests.sh)
foreach(case camera_cut zero_intrinsic eval_far infer_far_formats pretrain_huge_image)
  add_test(NAME tool.input_${case} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/bad_input_tests.sh $<TARGET_FILE:limoe_train>
    ${REL}/bad_input ${case} ${EVD}/probe ${EVD}/data ${PROJECT_SOURCE_DIR}/configs/pretrain_minkunet34-tiny_slidr-tiny_synthetic.json)
endforeach()
set_tests_properties(tool.input_eval_far tool.input_infer_far_formats PROPERTIES DEPENDS tool.eval_train)
# --work-dir inside a data root; analyze / demo --out into a foreign folder
limoe_tool_test(out_work_dir_in_data fail "--work-dir ${EVD}/data/run: is the input folder (or inside it) given by data.train.root"
  probe --config ${PROBE_CFG} -w ${EVD}/data/run --quiet --set init_from=null --set data.train.root=${EVD}/data
  --set data.val=null --set train.num_workers=0)
limoe_tool_test(out_analyze_over_input fail "--out ${EVD}/probe/checkpoints/last.ckpt: is the input file given by --checkpoint"
  analyze --config ${PROBE_CFG} --checkpoint ${EVD}/probe/checkpoints/last.ckpt --out ${EVD}/probe/checkpoints/last.ckpt)
limoe_tool_test(out_analyze_foreign fail "--out ${EVD}/probe: the folder is not empty"
  analyze --config ${PROBE_CFG} --checkpoint ${EVD}/probe/checkpoints/last.ckpt --out ${EVD}/probe)
limoe_tool_test(analyze_similarity_query_range fail "--query 99999999: the scan" analyze --similarity
  --checkpoint ${EVD}/probe --input ${EVD}/data --query 99999999 --out ${REL}/similarity_bad)
limoe_tool_test(analyze_similarity_not_checkpoint fail "README.md: not a LiMoE checkpoint" analyze --similarity
  --checkpoint ${PROJECT_SOURCE_DIR}/README.md --input ${EVD}/data --out ${REL}/similarity_bad)
limoe_tool_test(analyze_similarity_encoder_not_stage1 fail "--image-encoder needs a stage-1 (pretrain) checkpoint"
  analyze --similarity --checkpoint ${EVD}/probe --image-encoder ${EVD}/probe --input ${EVD}/data --out ${REL}/similarity_bad)
limoe_tool_test(analyze_similarity_two_queries fail "--query and --query-xyz: give one of them" analyze --similarity
  --checkpoint ${EVD}/probe --input ${EVD}/data --query 1 --query-xyz 1 2 3 --out ${REL}/similarity_bad)
limoe_tool_test(analyze_similarity_over_input fail "is the input folder (or inside it) given by --input" analyze --similarity
  --checkpoint ${EVD}/probe --input ${EVD}/data --out ${EVD}/data/similarity)
set_tests_properties(tool.analyze_similarity_query_range tool.analyze_similarity_not_checkpoint
  tool.analyze_similarity_encoder_not_stage1 tool.analyze_similarity_two_queries tool.analyze_similarity_over_input
  PROPERTIES DEPENDS tool.eval_train)
# multi-sweep input (data.<part>.sweeps, docs/real_datasets.md): a probe on a synthetic nuScenes world
# with sweeps, its eval and infer (key-frame points only), and the refusals
set(SWD ${SCRATCH}/sweeps)
limoe_tool_test(sweeps_generate ok "nuscenes layout" generate --out ${SWD}/data --scans 3 --layout nuscenes --sweeps 2
  --cameras 1 --seed 3)
set(SWEEP_PROBE probe -c ${PROJECT_SOURCE_DIR}/configs/probe_minkunet34-tiny_linear-tiny_synthetic.json --quiet
  --set init_from=null --set data.train.root=${SWD}/data --set data.val.root=${SWD}/data --set data.train.sweeps=2
  --set data.val.sweeps=2 --set train.max_steps=2 --set train.num_workers=0 --set probe.cache_features=false)
limoe_tool_test(sweeps_probe ok "eval (end, step 2)" --threads 2 ${SWEEP_PROBE} -w ${SWD}/run --set model.backbone.in_channels=5)
limoe_tool_test(sweeps_in_channels fail "model.backbone.in_channels is 4 but data.train.sweeps = 2 gives 5 point columns"
  ${SWEEP_PROBE} -w ${SWD}/run_bad)
limoe_tool_test(sweeps_eval ok "3 scans" eval -c ${SWD}/run -q)
limoe_tool_test(sweeps_infer ok "predicted 3 scans" infer -c ${SWD}/run -i ${SWD}/data -o ${SWD}/infer)
limoe_tool_test(sweeps_infer_scan_file fail "takes 2 earlier sweeps per scan" infer -c ${SWD}/run
  -i ${SWD}/data/samples/LIDAR_TOP -o ${SWD}/infer_files)
set_tests_properties(tool.sweeps_probe tool.sweeps_in_channels PROPERTIES DEPENDS tool.sweeps_generate)
set_tests_properties(tool.sweeps_eval tool.sweeps_infer tool.sweeps_infer_scan_file PROPERTIES DEPENDS tool.sweeps_probe)
limoe_tool_test(out_demo_foreign fail "--out ${EVD}/probe: the folder is not empty"
  demo --quick --out ${EVD}/probe)
set_tests_properties(tool.input_num_classes tool.input_in_channels tool.input_voxel_size_tiny
  tool.out_work_dir_in_data tool.out_analyze_over_input tool.out_analyze_foreign tool.out_demo_foreign
  PROPERTIES DEPENDS tool.eval_train)

# 5. faults of a training run (tests/tools/fault_tests.sh)
foreach(scenario lock sigterm sigint kill9 enospc export_full)
  add_test(NAME tool.fault_${scenario} COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/fault_tests.sh $<TARGET_FILE:limoe_train>
    ${PROBE_CFG} ${EVD}/data ${REL}/faults ${scenario})
  set_tests_properties(tool.fault_${scenario} PROPERTIES TIMEOUT 600 DEPENDS tool.eval_train)
endforeach()

# 6. infer --submission nuscenes (devkit rules), eval --tta / mAcc, best.ckpt and cp -r (tests/tools/submission_tests.sh)
add_test(NAME tool.submission COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/submission_tests.sh $<TARGET_FILE:limoe_train>
  ${PROJECT_SOURCE_DIR} ${SCRATCH})
set_tests_properties(tool.submission PROPERTIES TIMEOUT 600)
# --- zoo formats and splits (issue 17): scan files of every format predict identically; built-in
# nuScenes splits and SLidR fractions; plots and the console log of a run.
add_test(NAME tool.scan_formats_identical COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/scan_format_tests.sh
  $<TARGET_FILE:limoe_train> ${FX} ${EVD}/probe ${SCRATCH}/scan_formats)
set_tests_properties(tool.scan_formats_identical PROPERTIES DEPENDS tool.eval_train SKIP_RETURN_CODE 77 TIMEOUT 300)
add_test(NAME tool.nuscenes_splits COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/split_tests.sh
  $<TARGET_FILE:limoe_train> ${EVD}/probe ${SCRATCH}/splits)
set_tests_properties(tool.nuscenes_splits PROPERTIES DEPENDS tool.eval_train TIMEOUT 300)
limoe_tool_test(help_splits ok "--percent" splits --help)
limoe_tool_test(splits_missing_root fail "no/such/root" splits --data ${SCRATCH}/no/such/root --out ${SCRATCH}/x.txt)
limoe_tool_test(inspect_bad_pcd fail "header_only.pcd" inspect ${CMAKE_CURRENT_SOURCE_DIR}/configs/header_only.pcd)
limoe_tool_test(plot_run ok "val_miou.png" plot ${EVD}/probe --out ${SCRATCH}/plots)
set_tests_properties(tool.plot_run PROPERTIES DEPENDS tool.eval_train)
add_test(NAME tool.plot_files COMMAND ls ${SCRATCH}/plots/loss.png ${SCRATCH}/plots/lr.png ${EVD}/probe/console.log)
set_tests_properties(tool.plot_files PROPERTIES DEPENDS tool.plot_run)
# A run that fails ends its console.log with the error paragraph the console showed.
limoe_tool_test(console_log_failed_run fail "no_such_root" probe
  --config ${PROJECT_SOURCE_DIR}/configs/probe_minkunet34-tiny_linear-tiny_synthetic.json --work-dir ${SCRATCH}/failed_run
  --quiet --set init_from=null --set data.train.root=${SCRATCH}/no_such_root --set data.val=null)
add_test(NAME tool.console_log_has_error COMMAND grep -q "^error: .*no_such_root" ${SCRATCH}/failed_run/console.log)
set_tests_properties(tool.console_log_has_error PROPERTIES DEPENDS tool.console_log_failed_run)
limoe_tool_test(plot_not_a_run fail "metrics.jsonl" plot ${SCRATCH}/no_such_run)
limoe_tool_test(plot_bad_line fail "bad_metrics/metrics.jsonl:2" plot ${CMAKE_CURRENT_SOURCE_DIR}/configs/bad_metrics)

# Stage 1 in the SuperFlow paradigm: a synthetic sequence with sweeps (3 key frames of one scene,
# 2 sweeps before each later one), two steps of the tiny synthetic config from random weights
# (neighbours, dense clouds and all three terms); then the real nuScenes key frame (one frame,
# no sweeps: slic superpixels, temporal weight 0, dense = the key sweep), skipped without fixtures.
set(SFD ${SCRATCH}/superflow)
add_test(NAME tool.superflow_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${SFD})
limoe_tool_test(superflow_generate ok "wrote 3 nuscenes-like scans" generate --out ${SFD}/seq --layout nuscenes
  --cameras 1 --scans 3 --scans-per-scene 3 --sweeps 2 --azimuth-steps 360 --seed 3)
set_tests_properties(tool.superflow_generate PROPERTIES DEPENDS tool.superflow_clean)
limoe_tool_test(superflow_inspect_sweeps ok "\"scans\": 3" inspect ${SFD}/seq --json)
set_tests_properties(tool.superflow_inspect_sweeps PROPERTIES DEPENDS tool.superflow_generate)
limoe_tool_test(superflow_pretrain_synthetic ok "[train] done:"
  --threads 2 pretrain -c ${PROJECT_SOURCE_DIR}/configs/pretrain_minkunet34-tiny_superflow-tiny_synthetic.json
  -w ${SFD}/run --set data.train.root=${SFD}/seq --set data.val=null --set init_from=null
  --set train.max_steps=2 --set train.batch_size=1 --set train.num_workers=1 --set train.log_every=1
  --set model.image_encoder.width=0.25 --set model.image_encoder.blocks=1)
set_tests_properties(tool.superflow_pretrain_synthetic PROPERTIES DEPENDS tool.superflow_generate)
add_test(NAME tool.superflow_metrics COMMAND grep -q "\"loss_temporal\"" ${SFD}/run/metrics.jsonl)
set_tests_properties(tool.superflow_metrics PROPERTIES DEPENDS tool.superflow_pretrain_synthetic)
add_test(NAME tool.superflow_pretrain_nuscenes_fixture COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/superflow_fixture.sh
  $<TARGET_FILE:limoe_train> ${FX} ${PROJECT_SOURCE_DIR}/configs/pretrain_minkunet34_superflow-100e_nuscenes.json
  ${SFD}/fixture)
set_tests_properties(tool.superflow_pretrain_nuscenes_fixture PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)
limoe_tool_test(superflow_sweeps_kitti fail "--sweeps needs --layout nuscenes"
  generate --out ${SFD}/bad --layout kitti --sweeps 2)
limoe_tool_test(superflow_slic_temporal fail "pretrain.superflow.weights: the temporal (flow) term"
  pretrain -c ${PROJECT_SOURCE_DIR}/configs/pretrain_minkunet34-tiny_superflow-tiny_synthetic.json -w ${SFD}/bad_run
  --set pretrain.superflow.superpixels=slic)
