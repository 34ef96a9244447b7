# limoe_train: the one binary (CLI11 subcommands). Each subcommand lives in its own command_*.cc.
add_executable(limoe_train
  limoe_train.cpp
  command_bench.cc
  command_corrupt.cc
  command_data.cc
  command_eval.cc
  command_demo.cc
  command_export.cc
  command_info.cc
  command_models.cc
  command_stages.cc
  command_analyze.cc
  command_convert.cc
  command_splits.cc
  command_plot.cc
)
# --no-as-needed: keep liblimoe_ops in DT_NEEDED even where no symbol of it is called directly,
# so its TORCH_LIBRARY registration runs (see docs/toolchain.md pitfall 4).
target_link_libraries(limoe_train PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed
  limoe_stages limoe_backbones limoe_core CLI11::CLI11)
limoe_warnings(limoe_train)
install(TARGETS limoe_train RUNTIME DESTINATION bin)
