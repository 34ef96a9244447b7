# bench: benchmark drivers are subcommands of limoe_train (see tools/); this folder holds extra ones.

# --- corruptions ---
# limoe_bench_corruptions: ms per scan of each of the 24 Robo3D settings on the real SemanticKITTI
# fixture scan (plus the one-time fog table / snowflake plane cost).
add_executable(limoe_bench_corruptions bench_corruptions.cc)
target_link_libraries(limoe_bench_corruptions PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed limoe_core)
target_compile_definitions(limoe_bench_corruptions PRIVATE LIMOE_FIXTURES_DIR="${LIMOE_FIXTURES_DIR}")
limoe_warnings(limoe_bench_corruptions)
