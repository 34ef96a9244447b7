# limoe_backbones: the 3D experts (MinkUNet-34, SPVCNN, FRNet), their sparse/dense modules, the
# registry and the image encoders. nn-module code: uses the shared <torch/torch.h> PCH.
add_library(limoe_backbones STATIC
  backbone.cc
  sparse_tensor.cc
  sparse_modules.cc
  dense_modules.cc
  voxel_view.cc
  minkunet.cc
  spvcnn.cc
  frnet.cc
  registry.cc
  precision.cc
  image_encoder.cc
  image_encoder_torchscript.cc
)
target_include_directories(limoe_backbones PUBLIC
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}>
  $<INSTALL_INTERFACE:include>)
target_link_libraries(limoe_backbones PUBLIC limoe_core torch)
limoe_use_torch_pch(limoe_backbones)
limoe_warnings(limoe_backbones)
