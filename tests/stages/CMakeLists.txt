# stages_tests: engine (optimizer, schedule, checkpoints, trainer, data, distributed), losses, MoE.
# Edit only your block of the source list.
set(LIMOE_STAGES_TEST_SOURCES)

# --- engine ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  engine_fixtures.cc
  test_optimizer.cc
  test_one_cycle.cc
  checkpoint_bytes.cc
  test_checkpoint.cc
  test_checkpoint_reader.cc
  test_augment.cc
  test_data_loader.cc
  test_trainer.cc
  test_best_checkpoint.cc
  test_distributed.cc
  test_run_plots.cc
)

# --- losses and moe ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  test_losses.cc
  test_moe_layer.cc
)

# --- stage 1 and probe ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  pretrain_fixtures.cc
  test_pretrain.cc
  test_superflow.cc
  test_probe.cc
)

# --- cml, sms, analysis ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  test_cml_fixtures.cc
  eval_fixtures.cc
  test_cml.cc
  test_sms.cc
  test_analysis.cc
  test_similarity.cc
  test_multi_sweep.cc
)

# --- eval ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  test_eval_segmentor.cc
  test_eval_runner.cc
  test_tta.cc
  test_submission.cc
)

# --- export ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  test_export.cc
  test_export_checkpoint.cc
)

# --- convert ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  test_convert.cc
)

# --- configs: every shipped config resolves and reads strictly ---
list(APPEND LIMOE_STAGES_TEST_SOURCES
  test_configs.cc
  test_config_chain.cc
  test_data_source.cc
)

limoe_add_test_binary(stages_tests ${LIMOE_STAGES_TEST_SOURCES})
target_link_libraries(stages_tests PRIVATE limoe_stages)
limoe_use_torch_pch(stages_tests)
# The shared PCH is compiled -fPIC (for libraries); executables get -fPIE, which GCC refuses to
# mix with it. A later -fPIC wins and links fine into a PIE.
target_compile_options(stages_tests PRIVATE -fPIC)

# --- engine: the worker process the distributed test launches (2 ranks vs 1 rank) ---
add_executable(dist_worker dist_worker.cc engine_fixtures.cc)
target_link_libraries(dist_worker PRIVATE limoe_stages torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed)
target_include_directories(dist_worker PRIVATE ${PROJECT_SOURCE_DIR})
limoe_warnings(dist_worker)
limoe_use_torch_pch(dist_worker)
target_compile_options(dist_worker PRIVATE -fPIC)
# test_distributed.cc finds it at <build>/tests/stages/dist_worker (limoe::test::binary_path).
add_dependencies(stages_tests dist_worker)
