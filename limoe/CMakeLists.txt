# limoe_core: data model, readers, synthetic world, geometry, metrics, config and I/O.
# Explicit source lists per area; each area is owned by one piece of work, edit only your block.
set(LIMOE_CORE_SOURCES)

# --- data model, splits, metrics, progress (foundation) ---
list(APPEND LIMOE_CORE_SOURCES
  data/dataset.cc
  data/scan.cc
  data/splits.cc
  io/atomic_file.cc
  io/console_log.cc
  io/dir_lock.cc
  io/interrupt.cc
  io/output_guard.cc
  io/progress.cc
  io/resources.cc
  io/runtime.cc
  config/config.cc
  geometry/camera_projection.cc
  geometry/image_pairing.cc
  geometry/superpixels.cc
  geometry/slic_full_resolution.cc
  metrics/confusion.cc
)

# --- readers and label maps ---
list(APPEND LIMOE_CORE_SOURCES
  data/camera_files.cc
  data/file_bytes.cc
  data/fraction_splits.cc
  data/image_io.cc
  data/json_records.cc
  data/kitti_calib.cc
  data/kitti_reader.cc
  data/kitti_flat_reader.cc
  data/label_map.cc
  data/nuscenes_reader.cc
  data/nuscenes_splits.cc
  data/nuscenes_tables.cc
  data/npy_reader.cc
  data/pcd_reader.cc
  data/ply_reader.cc
  data/point_columns.cc
  data/point_file.cc
  data/scan_file.cc
  data/rigid_transform.cc
  data/ring_recovery.cc
  data/sweeps.cc
  data/multi_sweep_scan.cc
)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/configs/label_maps DESTINATION share/limoe/configs
  FILES_MATCHING PATTERN "*.json")

# --- synthetic world ---
list(APPEND LIMOE_CORE_SOURCES
  data/synthetic/camera.cc
  data/synthetic/classes.cc
  data/synthetic/files.cc
  data/synthetic/geometry.cc
  data/synthetic/lidar.cc
  data/synthetic/scene.cc
  data/synthetic/tracer.cc
  data/synthetic/world.cc
  data/synthetic/writer_kitti.cc
  data/synthetic/writer_nuscenes.cc
)

# --- corruptions ---
list(APPEND LIMOE_CORE_SOURCES
  corrupt/beam_missing.cc
  corrupt/corrupt_dataset.cc
  corrupt/corrupt_loop.cc
  corrupt/corruption.cc
  corrupt/corruption_registry.cc
  corrupt/cross_sensor.cc
  corrupt/crosstalk.cc
  corrupt/fog.cc
  corrupt/fog_tables.cc
  corrupt/incomplete_echo.cc
  corrupt/laser_calibration.cc
  corrupt/laser_model.cc
  corrupt/motion_blur.cc
  corrupt/snow.cc
  corrupt/snow_particles.cc
  corrupt/wet_ground.cc
  metrics/robustness.cc
)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/configs/robustness DESTINATION share/limoe/configs
  FILES_MATCHING PATTERN "*.json")

# --- eval: prediction files and pictures ---
list(APPEND LIMOE_CORE_SOURCES
  corrupt/corrupt_nuscenes.cc
  io/prediction_files.cc
  viz/palette.cc
  viz/bev.cc
  viz/line_plot.cc
  viz/colormap.cc
  viz/range_image.cc
)

# --- pth interop: torch.save checkpoints read and written without Python (io/pth/README.md) ---
list(APPEND LIMOE_CORE_SOURCES
  io/pth/pickle_value.cc
  io/pth/pickler.cc
  io/pth/pth_file.cc
  io/pth/pth_fuzz.cc
  io/pth/unpickler.cc
  io/pth/zip_directory.cc
  io/pth/torch_archive_check.cc
  io/pth/script_object.cc
)

add_library(limoe_core STATIC ${LIMOE_CORE_SOURCES})
target_include_directories(limoe_core PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(limoe_core PUBLIC limoe_ops torch ${OpenCV_LIBS} nlohmann_json::nlohmann_json Eigen3::Eigen Threads::Threads)
# Path and version macros only on the files that read them: a definition on every TU would make
# each clone folder miss the compiler cache everywhere.
# resources.cc finds the shipped configs/ in the source tree for build-tree runs (label maps,
# robustness baselines, the models tool).
set_source_files_properties(io/resources.cc PROPERTIES COMPILE_DEFINITIONS LIMOE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
set_source_files_properties(io/runtime.cc PROPERTIES COMPILE_DEFINITIONS LIMOE_VERSION_STRING="${PROJECT_VERSION}")
target_link_libraries(limoe_core PRIVATE ${CMAKE_DL_LIBS})
limoe_warnings(limoe_core)
