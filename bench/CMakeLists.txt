# bench: benchmark drivers that print figures (they never fail on time). Figures and the commands
# behind them go to docs/benchmarks.md.
# limoe_bench_ops: kernel maps vs std::unordered_map, sparse conv vs dense torch::mm GFLOP/s, and
# 1 -> 2 thread speed-up, on the real SemanticKITTI and nuScenes fixture scans.
# limoe_bench_peak: the dense fp32 floors any bench can print against (peak_rate.h): torch::mm_out
# and this CPU's real peak from our own AVX-512 tile GEMM.
# (+ measure.h: the clocks, best-of-N timing and memory figures every bench shares)
add_library(limoe_bench_peak STATIC peak_rate.cc measure.cc)
target_link_libraries(limoe_bench_peak PUBLIC torch limoe_ops)
limoe_warnings(limoe_bench_peak)

add_executable(limoe_bench_ops bench_ops.cc)
target_link_libraries(limoe_bench_ops PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed
  limoe_bench_peak)
target_compile_definitions(limoe_bench_ops PRIVATE LIMOE_FIXTURES_DIR="${LIMOE_FIXTURES_DIR}")
limoe_warnings(limoe_bench_ops)

# --- corruptions ---
# limoe_bench_corruptions: ms per scan of each of the 24 Robo3D settings on the real SemanticKITTI
# fixture scan (plus the one-time fog table / snowflake plane cost).
add_executable(limoe_bench_corruptions bench_corruptions.cc)
target_link_libraries(limoe_bench_corruptions PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed limoe_core)
target_compile_definitions(limoe_bench_corruptions PRIVATE LIMOE_FIXTURES_DIR="${LIMOE_FIXTURES_DIR}")
limoe_warnings(limoe_bench_corruptions)

# --- backbones ---
# limoe_bench_backbones: forward ms per scan of the paper-size MinkUNet-34, SPVCNN and FRNet on the
# real SemanticKITTI and nuScenes fixture scans, peak memory, and the FLOP floor of the same run.
add_executable(limoe_bench_backbones bench_backbones.cc)
target_link_libraries(limoe_bench_backbones PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed limoe_backbones limoe_bench_peak)
target_compile_definitions(limoe_bench_backbones PRIVATE LIMOE_FIXTURES_DIR="${LIMOE_FIXTURES_DIR}"
  LIMOE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
limoe_warnings(limoe_bench_backbones)

# --- cml, sms, analysis ---
# limoe_bench_sms: SMS inference at paper size (FRNet + MinkUNet-34 + SPVCNN + MoE) on the real
# nuScenes fixture scan: scans/s, ms per net, parameters and peak memory.
add_executable(limoe_bench_sms bench_sms.cc)
target_link_libraries(limoe_bench_sms PRIVATE torch -Wl,--no-as-needed limoe_ops -Wl,--as-needed limoe_stages limoe_bench_peak)
target_compile_definitions(limoe_bench_sms PRIVATE LIMOE_FIXTURES_DIR="${LIMOE_FIXTURES_DIR}"
  LIMOE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
limoe_warnings(limoe_bench_sms)
limoe_use_torch_pch(limoe_bench_sms)
target_compile_options(limoe_bench_sms PRIVATE -fPIC)
