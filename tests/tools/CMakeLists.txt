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
limoe_tool_test(eval_probe ok "mIoU" eval --checkpoint ${EVD}/probe --data ${EVD}/data --out ${EVD}/eval.json --confusion -q)
add_test(NAME tool.eval_json COMMAND grep -q "\"per_class\"" ${EVD}/eval.json)
limoe_tool_test(eval_default_data ok "from the checkpoint's config" eval --checkpoint ${EVD}/probe -q)
limoe_tool_test(eval_missing_checkpoint fail "no/such.ckpt" eval --checkpoint ${EVD}/no/such.ckpt --data ${EVD}/data)
limoe_tool_test(eval_wrong_classes fail "19 classes" eval --checkpoint ${EVD}/probe --data ${FX}/squeezesegv3/sample_data
  --label-dir velodyne -q)
limoe_tool_test(eval_bad_split fail "--split" eval --checkpoint ${EVD}/probe --data ${EVD}/data --split nope -q)
limoe_tool_test(eval_corrupt ok "crosstalk/heavy" corrupt --input ${EVD}/data --sequences all --output ${EVD}/corrupt
  --corruptions beam_missing crosstalk --benchmark nuscenes-c)
limoe_tool_test(eval_robustness ok "mCE" eval --checkpoint ${EVD}/probe --robustness ${EVD}/corrupt --out ${EVD}/robust.json -q)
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
foreach(t demo_quick_files demo_other_args cml_cli sms_cli analyze_cml)
  set_tests_properties(tool.${t} PROPERTIES FIXTURES_REQUIRED demo_quick)
endforeach()
limoe_tool_test(cml_bad_key fail "cml.no_such_key" cml -c ${PROJECT_SOURCE_DIR}/configs/cml_minkunet34-tiny_moe-tiny_synthetic.json
  -w ${SCRATCH}/cml_bad --set cml.no_such_key=1)
limoe_tool_test(sms_bad_key fail "model.moe.stratgy" sms -c ${PROJECT_SOURCE_DIR}/configs/sms_frnet-minkunet34-spvcnn34-tiny_moe-tiny-1pct_synthetic.json
  -w ${SCRATCH}/sms_bad --set model.moe.stratgy=\"add\")
