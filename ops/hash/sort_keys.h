// Sorting and de-duplicating packed voxel keys (LSD radix sort on the bytes that vary). Not for:
// keys of other layouts with a meaningful top bit (any uint64 works, but only packed keys make
// the skipped bytes common).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace limoe::ops::hash {

// Sorts keys ascending; byte positions where every key agrees cost nothing.
void sort_keys(std::vector<uint64_t>& keys);
void sort_keys(uint64_t* keys, size_t n);

// Sorts and removes duplicates.
void sort_unique_keys(std::vector<uint64_t>& keys);

}  // namespace limoe::ops::hash
