# limoe_tests: data model, readers, synthetic world, metrics, splits, config.
# Edit only your block of the source list.
set(LIMOE_TEST_SOURCES)
# --- foundation ---
list(APPEND LIMOE_TEST_SOURCES
  data/test_scan.cc
  data/test_splits.cc
  data/test_nuscenes_splits.cc
  data/test_scan_files.cc
  config/test_config.cc
  config/test_config_values.cc
  geometry/test_camera_projection.cc
  geometry/test_image_pairing.cc
  geometry/test_superpixels.cc
  io/test_io.cc
  io/test_console_log.cc
  io/test_reliability.cc
  io/test_resources.cc
  metrics/test_confusion.cc
  random/test_xoshiro256.cc
)
# --- readers ---
list(APPEND LIMOE_TEST_SOURCES
  data/reader_test_support.cc
  data/test_bad_input.cc
  data/test_kitti_reader.cc
  data/test_label_map.cc
  data/test_label_maps_zoo.cc
  data/test_nuscenes_reader.cc
)
# --- synthetic world ---
list(APPEND LIMOE_TEST_SOURCES
  data/test_synthetic_layouts.cc
  data/test_synthetic_support.cc
  data/test_synthetic_world.cc
  data/test_temporal.cc
)
# --- corruptions ---
list(APPEND LIMOE_TEST_SOURCES
  corrupt/corrupt_test_support.cc
  corrupt/test_corrupt_dataset.cc
  corrupt/test_nuscenes_corruptions.cc
  corrupt/test_registry.cc
  corrupt/test_robustness.cc
  corrupt/test_sensor_corruptions.cc
  corrupt/test_weather_corruptions.cc
)
# --- eval ---
list(APPEND LIMOE_TEST_SOURCES
  corrupt/test_corrupt_nuscenes.cc
  io/test_prediction_files.cc
  viz/test_viz.cc
  viz/test_colormap.cc
)
# --- pth interop ---
list(APPEND LIMOE_TEST_SOURCES
  io/test_pth.cc
  io/test_torch_archive_check.cc
)
limoe_add_test_binary(limoe_tests ${LIMOE_TEST_SOURCES})
target_link_libraries(limoe_tests PRIVATE limoe_core)
# pth interop: the helper tests/python/test_pth_io.py runs (dump / copy / write / torture).
add_executable(pth_dump io/pth_dump.cc)
target_link_libraries(pth_dump PRIVATE limoe_core)
limoe_warnings(pth_dump)
