// Umbrella header: every public op of liblimoe_ops (torch.ops.limoe.*) and library_version().
// Not for: the kernels (ops/cpu/, ops/autograd/) or the hash table (ops/hash/).
#pragma once

#include "ops/dense_linear.h"
#include "ops/devoxelize.h"
#include "ops/kernel_map.h"
#include "ops/frnet_range.h"
#include "ops/range_project.h"
#include "ops/scatter_reduce.h"
#include "ops/segment_mean.h"
#include "ops/sparse_conv.h"
#include "ops/version.h"
#include "ops/voxelize.h"
