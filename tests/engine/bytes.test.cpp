// ByteWriter / ByteReader: values and vectors round-trip, and running out of bytes names the
// source, the item and the offset instead of reading past the end.
#include <doctest/doctest.h>

#include <limits>

#include "ukmd/engine/bytes.h"

using namespace ukmd;

TEST_CASE("bytes: values and vectors round-trip in order") {
  ByteWriter w;
  w.put<int64_t>(-7);
  w.put_vec(std::vector<float>{1.5f, -2.25f});
  w.put_vec(std::vector<double>{});
  w.put_raw("ab");
  w.put<uint8_t>(9);
  ByteReader r{w.bytes, "test"};
  CHECK(r.get<int64_t>("a") == -7);
  CHECK(r.get_vec<float>("b") == std::vector<float>{1.5f, -2.25f});
  CHECK(r.get_vec<double>("c").empty());
  CHECK(r.take(2, "d") == "ab");
  CHECK_FALSE(r.done());
  CHECK(r.get<uint8_t>("e") == 9);
  CHECK(r.done());
}

TEST_CASE("bytes: a short or corrupt buffer throws InputError naming source, item and offset") {
  ByteWriter w;
  w.put<uint32_t>(5);
  w.put_vec(std::vector<float>{1, 2, 3});
  SUBCASE("truncated value") {
    ByteReader r{std::string_view(w.bytes).substr(0, 3), "[x] file 'f'"};
    CHECK_THROWS_WITH_AS(r.get<uint32_t>("the count"),
                         "[x] file 'f': truncated while reading the count (needs 4 bytes at offset 0, has 3)",
                         InputError);
  }
  SUBCASE("truncated vector") {
    ByteReader r{std::string_view(w.bytes).substr(0, w.bytes.size() - 1), "src"};
    r.get<uint32_t>("n");
    CHECK_THROWS_WITH_AS(r.get_vec<float>("the values"), doctest::Contains("src: truncated while reading the values"),
                         InputError);
  }
  SUBCASE("a length that would overflow") {
    ByteWriter bad;
    bad.put<uint64_t>(std::numeric_limits<uint64_t>::max());
    ByteReader r{bad.bytes, "src"};
    CHECK_THROWS_AS(r.get_vec<double>("the values"), InputError);
  }
}
