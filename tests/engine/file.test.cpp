#include <doctest/doctest.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>

#include "ukmd/engine/file.h"

namespace fs = std::filesystem;

namespace {
std::string slurp(const fs::path& p) {
  std::ifstream f(p, std::ios::binary);
  std::stringstream s;
  s << f.rdbuf();
  return s.str();
}
}  // namespace

TEST_CASE("write_file_durable replaces the file whole and leaves no temporary file") {
  const fs::path dir = fs::temp_directory_path() / "ukmd-file-test";
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path f = dir / "a.json";
  ukmd::write_file_durable(f, "first");
  CHECK(slurp(f) == "first");
  const std::string big(1 << 20, 'x');
  ukmd::write_file_durable(f, big);
  CHECK(slurp(f) == big);
  ukmd::write_file_durable(f, std::string_view("\0bin\0", 5));
  CHECK(slurp(f) == std::string("\0bin\0", 5));
  int entries = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++entries;
  CHECK(entries == 1);
  // A folder that does not exist: an error naming the file, nothing created.
  CHECK_THROWS_WITH_AS(ukmd::write_file_durable(dir / "missing" / "b.json", "x"), doctest::Contains("b.json"),
                       std::runtime_error);
  CHECK_FALSE(fs::exists(dir / "missing"));
  fs::remove_all(dir);
}
