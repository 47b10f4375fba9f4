#include "ukmd/nn/state_io.h"

#include <cstring>
#include <fstream>
#include <string>
#include <string_view>
#include <vector>

#include "ukmd/engine/bytes.h"
#include "ukmd/engine/check.h"
#include "ukmd/engine/file.h"

namespace ukmd::nn {
namespace {

constexpr char kMagic[8] = {'U', 'K', 'M', 'D', 'S', 'T', 'A', 'T'};

uint64_t fnv1a(const char* p, size_t n) {
  uint64_t h = 0xcbf29ce484222325ull;
  for (size_t i = 0; i < n; ++i) h = (h ^ static_cast<unsigned char>(p[i])) * 0x100000001b3ull;
  return h;
}

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
  throw InputError("[nn] state file '" + path.string() + "': " + what);
}

}  // namespace

template <class T>
void save_state(const std::filesystem::path& path, std::span<const StateEntry<T>> entries) {
  ByteWriter w;
  w.put_raw(std::string_view(kMagic, 8));
  w.put<uint32_t>(kStateFormatVersion);
  w.put<uint32_t>(static_cast<uint32_t>(entries.size()));
  for (const StateEntry<T>& e : entries) {
    UKMD_CHECK(e.data || e.shape.numel() == 0, "[nn] save_state: entry '" << e.name << "' has no data");
    w.put<uint32_t>(static_cast<uint32_t>(e.name.size()));
    w.put_raw(e.name);
    w.put<uint32_t>(static_cast<uint32_t>(e.shape.rank));
    for (int d = 0; d < e.shape.rank; ++d) w.put<int64_t>(e.shape.dims[d]);
    for (int64_t i = 0; i < e.shape.numel(); ++i) w.put<float>(static_cast<float>(e.data[i]));
  }
  w.put<uint64_t>(fnv1a(w.bytes.data(), w.bytes.size()));
  write_file_durable(path, w.bytes);
}

template <class T>
void load_state(const std::filesystem::path& path, std::span<const StateEntry<T>> entries) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot open for reading");
  const std::vector<unsigned char> buf((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  parse_state(buf, path, entries);
}

template <class T>
void parse_state(const std::vector<unsigned char>& buf, const std::filesystem::path& path,
                 std::span<const StateEntry<T>> entries) {
  ByteReader r{std::string_view(reinterpret_cast<const char*>(buf.data()), buf.size()),
               "[nn] state file '" + path.string() + "'"};
  if (r.take(8, "the magic") != std::string_view(kMagic, 8)) fail(path, "not a ukmd state file (bad magic)");
  const uint32_t version = r.get<uint32_t>("the version");
  if (version != kStateFormatVersion)
    fail(path, "format version " + std::to_string(version) + ", this build reads version " +
                   std::to_string(kStateFormatVersion));
  const uint32_t count = r.get<uint32_t>("the entry count");
  // Parse and validate everything first; copy only once the whole file is known good.
  std::vector<size_t> data_at(entries.size());
  for (size_t k = 0; k < count; ++k) {
    const std::string where = "entry " + std::to_string(k);
    const uint32_t len = r.get<uint32_t>(where + " (name length)");
    const std::string name(r.take(len, where + " (name)"));
    const std::string ew = "entry " + std::to_string(k) + " '" + name + "'";
    const uint32_t rank = r.get<uint32_t>(ew + " (rank)");
    if (rank > ad::Shape::kMaxRank) fail(path, ew + " has rank " + std::to_string(rank));
    ad::Shape shape;
    shape.rank = static_cast<int>(rank);
    for (uint32_t d = 0; d < rank; ++d) shape.dims[d] = r.get<int64_t>(ew + " (dims)");
    if (k >= entries.size())
      fail(path, "holds " + std::to_string(count) + " entries, the model has " + std::to_string(entries.size()) +
                     " (first extra: '" + name + "')");
    const StateEntry<T>& e = entries[k];
    if (name != e.name)
      fail(path, "entry " + std::to_string(k) + " is '" + name + "', the model expects '" + e.name + "'");
    if (shape != e.shape)
      fail(path, "entry '" + name + "' has shape " + shape.str() + " in the file, " + e.shape.str() + " in the model");
    r.need(static_cast<size_t>(shape.numel()) * sizeof(float), ew + " (data)");
    data_at[k] = r.pos;
    r.pos += static_cast<size_t>(shape.numel()) * sizeof(float);
  }
  if (count < entries.size())
    fail(path, "holds " + std::to_string(count) + " entries, the model has " + std::to_string(entries.size()) +
                   " (first missing: '" + entries[count].name + "')");
  const size_t hashed = r.pos;
  const uint64_t hash = r.get<uint64_t>("the checksum");
  if (hash != fnv1a(r.bytes.data(), hashed)) fail(path, "checksum mismatch (corrupted file)");
  if (r.pos != buf.size()) fail(path, std::to_string(buf.size() - r.pos) + " trailing bytes after the checksum");
  for (size_t k = 0; k < entries.size(); ++k)
    for (int64_t i = 0; i < entries[k].shape.numel(); ++i) {
      float v;
      std::memcpy(&v, buf.data() + data_at[k] + static_cast<size_t>(i) * sizeof(float), sizeof(float));
      entries[k].data[i] = static_cast<T>(v);
    }
}

template void save_state(const std::filesystem::path&, std::span<const StateEntry<float>>);
template void save_state(const std::filesystem::path&, std::span<const StateEntry<double>>);
template void load_state(const std::filesystem::path&, std::span<const StateEntry<float>>);
template void load_state(const std::filesystem::path&, std::span<const StateEntry<double>>);
template void parse_state(const std::vector<unsigned char>&, const std::filesystem::path&,
                          std::span<const StateEntry<float>>);
template void parse_state(const std::vector<unsigned char>&, const std::filesystem::path&,
                          std::span<const StateEntry<double>>);

}  // namespace ukmd::nn
