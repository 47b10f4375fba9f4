// Saving and loading a model's state (parameters and BatchNorm running statistics) in a small
// versioned binary format, little-endian:
//   "UKMDSTAT" (8 bytes) | u32 version (= 1) | u32 entry count |
//   per entry: u32 name length | name bytes | u32 rank | i64 dims[rank] | f32 data[numel] |
//   u64 FNV-1a hash of every preceding byte.
// Values are stored as float32 whatever T is. Loading checks the magic, the version, the
// hash, and that the file holds exactly the model's entries in order with the same names and
// shapes; any mismatch or truncation throws ukmd::InputError naming the file and the entry.
// A save writes a temporary file next to the target, flushes it to disk and renames it over
// the target, so a reader never sees a half-written file.
#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <vector>

#include "ukmd/nn/layers.h"

namespace ukmd::nn {

inline constexpr uint32_t kStateFormatVersion = 1;

// entries: the model's state, in its order; data is read.
template <class T>
void save_state(const std::filesystem::path& path, std::span<const StateEntry<T>> entries);

// entries: the model's state, in its order; data is overwritten only when the whole file
// has been validated (a failed load leaves the model unchanged).
template <class T>
void load_state(const std::filesystem::path& path, std::span<const StateEntry<T>> entries);

// As load_state, from the file's bytes already in memory; `path` names it in messages.
template <class T>
void parse_state(const std::vector<unsigned char>& bytes, const std::filesystem::path& path,
                 std::span<const StateEntry<T>> entries);

}  // namespace ukmd::nn
