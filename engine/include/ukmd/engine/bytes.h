// Plain values as bytes and back, for the binary files and messages of one build: the encoder
// state files (nn/state_io.h) and the results that MPI ranks exchange (pipeline run). Values
// are trivially copyable and stored in native byte order; a vector is its length (uint64)
// then its elements. The reader is bounds-checked: running out of bytes throws InputError
// naming the source, what was being read, the offset and the sizes.
#pragma once

#include <cstdint>
#include <cstring>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "ukmd/engine/check.h"

namespace ukmd {

struct ByteWriter {
  std::string bytes;
  template <class V>
  void put(const V& v) {
    static_assert(std::is_trivially_copyable_v<V>);
    bytes.append(reinterpret_cast<const char*>(&v), sizeof(V));
  }
  template <class V>
  void put_vec(const std::vector<V>& v) {
    static_assert(std::is_trivially_copyable_v<V>);
    put<uint64_t>(v.size());
    bytes.append(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(V));
  }
  void put_raw(std::string_view s) { bytes.append(s); }
};

struct ByteReader {
  std::string_view bytes;
  std::string source;  // the errors' prefix, e.g. "[nn] state file 'a.ukmdstate'"
  size_t pos = 0;

  // Throws unless n more bytes are left; `where` names what they hold.
  void need(size_t n, std::string_view where) const {
    if (bytes.size() - pos < n)
      throw InputError(source + ": truncated while reading " + std::string(where) + " (needs " + std::to_string(n) +
                       " bytes at offset " + std::to_string(pos) + ", has " + std::to_string(bytes.size()) + ")");
  }
  template <class V>
  V get(std::string_view where) {
    static_assert(std::is_trivially_copyable_v<V>);
    need(sizeof(V), where);
    V v;
    std::memcpy(&v, bytes.data() + pos, sizeof(V));
    pos += sizeof(V);
    return v;
  }
  template <class V>
  std::vector<V> get_vec(std::string_view where) {
    const auto n = get<uint64_t>(where);
    // checked by division: a corrupt length must not overflow n * sizeof(V)
    if (n > (bytes.size() - pos) / sizeof(V))
      throw InputError(source + ": truncated while reading " + std::string(where) + " (" + std::to_string(n) +
                       " elements of " + std::to_string(sizeof(V)) + " bytes at offset " + std::to_string(pos) +
                       ", has " + std::to_string(bytes.size()) + ")");
    std::vector<V> v(static_cast<size_t>(n));
    if (n) std::memcpy(v.data(), bytes.data() + pos, v.size() * sizeof(V));
    pos += v.size() * sizeof(V);
    return v;
  }
  std::string_view take(size_t n, std::string_view where) {
    need(n, where);
    const std::string_view s = bytes.substr(pos, n);
    pos += n;
    return s;
  }
  bool done() const { return pos == bytes.size(); }
};

}  // namespace ukmd
