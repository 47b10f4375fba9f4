// Durable file replacement: what a run writes (checkpoints, results, exports) either appears
// whole under its name or not at all, and survives a power cut once the call returns.
#pragma once

#include <filesystem>
#include <string_view>

namespace ukmd {

// Writes `bytes` to a sibling temporary file (unique per process and thread), fsyncs it,
// renames it over `path` and fsyncs the folder, so the new name is on disk too. Throws
// std::runtime_error naming `path` on any failure (the temporary file is removed).
void write_file_durable(const std::filesystem::path& path, std::string_view bytes);

}  // namespace ukmd
