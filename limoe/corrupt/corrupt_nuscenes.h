// Writes corrupted copies of a nuScenes-layout dataset the way nuScenes-C is laid out:
// <out>/<corruption>/<severity>/{samples/LIDAR_TOP/*.pcd.bin, lidarseg/<version>/*_lidarseg.bin,
// <version>/*.json}, each setting a dataset the nuScenes reader opens (cameras off).
// Not for: the SemanticKITTI layout (corrupt_dataset.h) or the corruptions themselves.
#pragma once

#include "limoe/corrupt/corrupt_dataset.h"

namespace limoe::corrupt {

// Every key frame of options.input_root (table folder options.version, "" = the only v1.0-*)
// that has lidarseg labels is corrupted in every selected setting. A .pcd.bin keeps its 5 columns
// (x, y, z, intensity, ring; the ring of the source point); a lidarseg file keeps each surviving
// point's category index, corrupted points get the smallest index the label map ignores. The
// relative file names and the JSON tables are those of the input (copied), plus dataset.json when
// the input has one, so the copy opens with the same label map. Manifest: <out>/corruptions.json
// (layout "nuscenes"). Throws naming the file on any I/O or format error and when a key frame has
// no lidarseg labels.
CorruptSummary write_corrupted_nuscenes(const CorruptOptions& options);

}  // namespace limoe::corrupt
