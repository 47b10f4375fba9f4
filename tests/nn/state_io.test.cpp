// Save/load of model state: round trip (parameters and running statistics), and clear errors
// on a mismatched, truncated or corrupted file.
#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <vector>

#include "ukmd/engine/check.h"
#include "ukmd/nn/pointnet.h"
#include "ukmd/nn/state_io.h"

using namespace ukmd;
namespace fs = std::filesystem;

namespace {

fs::path scratch_dir() {
  fs::path d = fs::path(UKMD_BINARY_DIR) / "tests" / "nn_state_io";
  fs::create_directories(d);
  return d;
}

nn::PointNetConfig cfg(int64_t mid = 32) {
  nn::PointNetConfig c;
  c.point_widths = {16, mid, 64};
  c.head_widths = {32};
  c.out_dim = 8;
  return c;
}

std::vector<char> read_bytes(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_bytes(const fs::path& p, const std::vector<char>& b) {
  std::ofstream out(p, std::ios::binary);
  out.write(b.data(), static_cast<std::streamsize>(b.size()));
}

}  // namespace

TEST_CASE("state save/load round trip") {
  const fs::path file = scratch_dir() / "roundtrip.ukmdstate";
  Rng r1(1), r2(2);
  nn::PointNetEncoder<float> a(cfg(), r1), b(cfg(), r2);
  // Non-trivial running statistics.
  a.state()[4].data[0] = 0.25f;  // bn1.running_mean[0] (conv1 w, b, bn1 w, b, then mean)
  REQUIRE(a.state()[4].name == "bn1.running_mean");
  a.save(file);
  CHECK(fs::exists(file));
  for (const auto& e : fs::directory_iterator(scratch_dir()))
    CHECK_MESSAGE(e.path().string().find(".tmp.") == std::string::npos, "left a temporary: " << e.path());
  b.load(file);
  auto sa = a.state(), sb = b.state();
  REQUIRE(sa.size() == sb.size());
  for (size_t k = 0; k < sa.size(); ++k)
    for (int64_t i = 0; i < sa[k].shape.numel(); ++i) REQUIRE(sa[k].data[i] == sb[k].data[i]);
  // A double model reads the same file (values are stored as float32).
  Rng r3(3);
  nn::PointNetEncoder<double> d(cfg(), r3);
  d.load(file);
  CHECK(d.state()[0].data[0] == double(sa[0].data[0]));
  // Saving again over an existing file replaces it.
  a.state()[0].data[0] = 42.0f;
  a.save(file);
  b.load(file);
  CHECK(b.state()[0].data[0] == 42.0f);
}

TEST_CASE("state load errors name the file and the mismatch") {
  const fs::path file = scratch_dir() / "model.ukmdstate";
  Rng r1(1);
  nn::PointNetEncoder<float> a(cfg(), r1);
  a.save(file);

  SUBCASE("shape mismatch") {
    Rng r(2);
    nn::PointNetEncoder<float> other(cfg(48), r);
    const float before = other.state()[0].data[0];
    CHECK_THROWS_WITH_AS(other.load(file),
                         doctest::Contains("'conv2.weight' has shape [32,16] in the file, [48,16] in the model"),
                         InputError);
    CHECK(other.state()[0].data[0] == before);  // nothing was overwritten
  }
  SUBCASE("entry mismatch") {
    nn::PointNetConfig c = cfg();
    c.variant = nn::PointNetVariant::kPaper;  // no bn3
    Rng r(2);
    nn::PointNetEncoder<float> other(c, r);
    CHECK_THROWS_WITH_AS(other.load(file), doctest::Contains("is 'bn3.weight', the model expects 'fc1.weight'"),
                         InputError);
  }
  SUBCASE("truncated") {
    std::vector<char> bytes = read_bytes(file);
    bytes.resize(bytes.size() / 2);
    const fs::path cut = scratch_dir() / "truncated.ukmdstate";
    write_bytes(cut, bytes);
    Rng r(2);
    nn::PointNetEncoder<float> other(cfg(), r);
    CHECK_THROWS_WITH_AS(other.load(cut), doctest::Contains("truncated"), InputError);
    CHECK_THROWS_WITH_AS(other.load(cut), doctest::Contains(cut.string().c_str()), InputError);
  }
  SUBCASE("corrupted") {
    std::vector<char> bytes = read_bytes(file);
    bytes[bytes.size() / 2] ^= 0x10;
    const fs::path bad = scratch_dir() / "corrupt.ukmdstate";
    write_bytes(bad, bytes);
    Rng r(2);
    nn::PointNetEncoder<float> other(cfg(), r);
    CHECK_THROWS_WITH_AS(other.load(bad), doctest::Contains("checksum mismatch"), InputError);
  }
  SUBCASE("not a state file, wrong version, missing file") {
    const fs::path junk = scratch_dir() / "junk.bin";
    write_bytes(junk, {'h', 'e', 'l', 'l', 'o', ' ', 'w', 'o', 'r', 'l', 'd', '!'});
    Rng r(2);
    nn::PointNetEncoder<float> other(cfg(), r);
    CHECK_THROWS_WITH_AS(other.load(junk), doctest::Contains("bad magic"), InputError);
    std::vector<char> bytes = read_bytes(file);
    bytes[8] = 7;  // version 7
    write_bytes(junk, bytes);
    CHECK_THROWS_WITH_AS(other.load(junk), doctest::Contains("format version 7"), InputError);
    CHECK_THROWS_WITH_AS(other.load(scratch_dir() / "absent.ukmdstate"), doctest::Contains("cannot open"), InputError);
  }
}
