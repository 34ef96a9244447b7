# limoe_stages: the training engine (optimizer, schedule, checkpoints, trainer, data loading,
# distributed) plus losses, the MoE layer and the stage trainers. Explicit source lists; each
# block is owned by one piece of work, edit only your block.
set(LIMOE_STAGES_SOURCES)

# --- engine ---
list(APPEND LIMOE_STAGES_SOURCES
  rng.cc
  optimizer.cc
  one_cycle.cc
  checkpoint.cc
  init_from.cc
  augment.cc
  data_loader.cc
  metrics_log.cc
  distributed.cc
  launcher.cc
  trainer.cc
  hooks.cc
)

# --- losses and moe ---
list(APPEND LIMOE_STAGES_SOURCES
  moe_layer.cc
  losses/point_scores.cc
  losses/cross_entropy.cc
  losses/lovasz_softmax.cc
  losses/boundary_loss.cc
  losses/contrastive_loss.cc
)

# --- stage 1 and probe ---
list(APPEND LIMOE_STAGES_SOURCES
  pretrain/dataset_config.cc
  pretrain/heads.cc
  pretrain/superpixel_pooling.cc
  pretrain/fused_pool_2d.cc
  pretrain/superpixel_cache.cc
  pretrain/superpoint_setup.cc
  pretrain/pretrain_task.cc
  pretrain_2d/pretrain_2d_task.cc
  labelled_task.cc
  probe/segmentation_task.cc
)

# --- cml, sms, analysis ---
list(APPEND LIMOE_STAGES_SOURCES
  cml/expert_net.cc
  cml/cml_task.cc
  sms/projected_labels.cc
  sms/sms_task.cc
  analysis/expert_loading.cc
  analysis/analyze.cc
)

# --- eval ---
list(APPEND LIMOE_STAGES_SOURCES
  eval/segmentor.cc
  eval/eval_record.cc
  eval/evaluate.cc
  eval/predict.cc
)

# --- export ---
list(APPEND LIMOE_STAGES_SOURCES
  export/script_writer.cc
  export/script_nets.cc
  export/export_model.cc
  export/export_checkpoint.cc
)

add_library(limoe_stages STATIC ${LIMOE_STAGES_SOURCES})
target_include_directories(limoe_stages PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(limoe_stages PUBLIC limoe_core torch)
limoe_warnings(limoe_stages)
limoe_use_torch_pch(limoe_stages)
# --- stage 1 and probe: the stage trainers build nets through the backbone registry ---
target_link_libraries(limoe_stages PUBLIC limoe_backbones)
