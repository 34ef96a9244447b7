# limoe_stages: the training engine (optimizer, schedule, checkpoints, trainer, data loading,
# distributed) plus losses, the MoE layer and the stage trainers. Explicit source lists; each
# block is owned by one piece of work, edit only your block.
set(LIMOE_STAGES_SOURCES)

# --- engine ---
list(APPEND LIMOE_STAGES_SOURCES
  engine/rng.cc
  engine/optimizer.cc
  engine/one_cycle.cc
  engine/checkpoint.cc
  engine/checkpoint_reader.cc
  engine/optimizer_state.cc
  engine/init_from.cc
  common/augment.cc
  engine/data_loader.cc
  engine/metrics_log.cc
  engine/run_plots.cc
  engine/distributed.cc
  engine/launcher.cc
  engine/trainer.cc
  engine/hooks.cc
  engine/checkpoint_files.cc
  engine/best_checkpoint.cc
)

# --- losses and moe ---
list(APPEND LIMOE_STAGES_SOURCES
  common/moe_layer.cc
  losses/point_scores.cc
  losses/cross_entropy.cc
  losses/lovasz_softmax.cc
  losses/boundary_loss.cc
  losses/contrastive_loss.cc
  losses/superflow_loss.cc
)

# --- stage 1 and probe ---
list(APPEND LIMOE_STAGES_SOURCES
  common/dataset_config.cc
  common/heads.cc
  common/superpixel_pooling.cc
  common/fused_pool_2d.cc
  common/superpixel_cache.cc
  common/superpoint_setup.cc
  pretrain/pretrain_task.cc
  pretrain/superflow_batch.cc
  pretrain/superflow_config.cc
  pretrain/view_consistent_superpixels.cc
  pretrain_2d/pretrain_2d_task.cc
  common/labelled_task.cc
  probe/segmentation_task.cc
)

# --- cml, sms, analysis ---
list(APPEND LIMOE_STAGES_SOURCES
  common/expert_net.cc
  cml/cml_task.cc
  sms/projected_labels.cc
  sms/sms_task.cc
  common/expert_loading.cc
  analysis/analyze.cc
  analysis/feature_sources.cc
  analysis/similarity_maps.cc
)

# --- eval ---
list(APPEND LIMOE_STAGES_SOURCES
  eval/segmentor.cc
  common/eval_record.cc
  eval/evaluate.cc
  eval/predict.cc
  eval/tta.cc
  eval/submission.cc
  eval/precision.cc
)

# --- export ---
list(APPEND LIMOE_STAGES_SOURCES
  export/script_writer.cc
  export/script_nets.cc
  export/export_model.cc
  export/export_checkpoint.cc
  export/export_tta.cc
)

# --- convert: upstream checkpoints in and out ---
list(APPEND LIMOE_STAGES_SOURCES
  convert/key_rules.cc
  convert/formats.cc
  convert/convert.cc
)

# --- the stage registry (what the CLI and the demo run) ---
list(APPEND LIMOE_STAGES_SOURCES registry.cc)

add_library(limoe_stages STATIC ${LIMOE_STAGES_SOURCES})
target_include_directories(limoe_stages PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(limoe_stages PUBLIC limoe_core torch)
limoe_warnings(limoe_stages)
limoe_use_torch_pch(limoe_stages)
# --- stage 1 and probe: the stage trainers build nets through the backbone registry ---
target_link_libraries(limoe_stages PUBLIC limoe_backbones)
