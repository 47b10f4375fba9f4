// ukmd-run's command line, run as a user would: flags that cannot change a checkpointed run are
// refused on --resume with or without the input, and out-of-range values never reach the run.
#include <doctest/doctest.h>

#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <initializer_list>
#include <string>

#include <nlohmann/json.hpp>
#include <sys/wait.h>
#include <unistd.h>

#include "ukmd/pipeline/load/mobility.h"

namespace fs = std::filesystem;

namespace {

const fs::path kBin = fs::path(UKMD_BINARY_DIR) / "tools";

// Exit status of a tool run through the shell, output discarded.
int run(const std::string& tool, const std::string& args) {
  const std::string cmd = (kBin / tool).string() + " " + args + " > /dev/null 2>&1";
  const int st = std::system(cmd.c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

// Every file of run folder `ref`'s `sub` folders (timing.json aside) byte-equal to `other`'s;
// returns how many were compared.
int compare_run(const fs::path& ref, const fs::path& other, std::initializer_list<const char*> subs) {
  int compared = 0;
  for (const char* sub : subs)
    for (const auto& e : fs::directory_iterator(ref / sub)) {
      const std::string name = e.path().filename().string();
      if (name == "timing.json") continue;
      CAPTURE(name);
      REQUIRE(fs::exists(other / sub / name));
      CHECK(ukmd::pipeline::read_text_file(e.path()) == ukmd::pipeline::read_text_file(other / sub / name));
      ++compared;
    }
  return compared;
}

}  // namespace

TEST_CASE("ukmd-run --resume refuses a changed non-resolve flag with or without the input") {
  const fs::path dir = fs::temp_directory_path() / "ukmd-tools-resume";
  fs::remove_all(dir);
  REQUIRE(run("ukmd-gen", "--category laptop --count 3 --seed 1 -o " + (dir / "data").string()) == 0);
  const std::string in = (dir / "data" / "Laptop").string(), out = (dir / "out").string();
  // A run stopped after its grouping checkpoint (tiny sizes: a fraction of a second).
  const std::string sizes =
      " --iterations 1 --grouping-epochs 5 --grouping-points 32 --cluster-size 2 --targets 1 --threads 1 -q";
  REQUIRE(run("ukmd-run", in + " -o " + out + " --stop-after 1" + sizes) == 3);
  for (const std::string flag : {"--seed 5", "--encoder-epochs 3", "--pose-level 3", "--profile paper"}) {
    CAPTURE(flag);
    CHECK(run("ukmd-run", "--resume -o " + out + " " + flag + " -q --stop-after 1") == 1);
    CHECK(run("ukmd-run", in + " --resume -o " + out + sizes + " " + flag + " --stop-after 1") == 1);
  }
  // The unchanged flags resume (and stop again after one more checkpoint).
  CHECK(run("ukmd-run", "--resume -o " + out + " --seed 0 -q --stop-after 1") == 3);
  fs::remove_all(dir);
}

TEST_CASE("ukmd-run: each configuration flag sets its key, as the same key in --config would") {
  const fs::path dir = fs::temp_directory_path() / "ukmd-tools-flags";
  fs::remove_all(dir);
  REQUIRE(run("ukmd-gen", "--category laptop --count 3 --seed 1 -o " + (dir / "data").string()) == 0);
  const std::string in = (dir / "data" / "Laptop").string();
  const std::string flags =
      " --iterations 2 --targets 1 --cluster-size 2 --pose-level 2 --grouping-epochs 5 --grouping-points 32"
      " --encoder-epochs 3 --motion-epochs 7 --forced-static largest_area --sampling exp --up-rotation true";
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "a").string() + flags + " --stop-after 1 --threads 1 -q") == 3);
  const nlohmann::json c =
      nlohmann::json::parse(ukmd::pipeline::read_text_file(dir / "a" / "checkpoints" / "config.json")).at("config");
  CHECK(c["iteration"]["iterations"] == 2);
  CHECK(c["iteration"]["targets"] == 1);
  CHECK(c["grouping"]["cluster_size"] == 2);
  CHECK(c["iteration"]["validation_targets"] == 2);  // follows the cluster size down
  CHECK(c["load"]["pose_level"] == 2);
  CHECK(c["grouping"]["epochs"] == 5);
  CHECK(c["grouping"]["points"] == 32);
  CHECK(c["encoder"]["epochs"] == 3);
  CHECK(c["motion"]["epochs"] == 7);
  CHECK(c["resolve"]["forced_static"] == "largest_area");
  CHECK(c["iteration"]["sampling"] == "exp");
  CHECK(c["load"]["random_up_rotation"] == true);
  // a value of the wrong kind for its key is a usage error before anything runs
  CHECK(run("ukmd-run", in + " -o " + (dir / "b").string() + " --up-rotation 1") == 2);
  CHECK(run("ukmd-run", in + " -o " + (dir / "b").string() + " --iterations 2.5") == 2);
  CHECK_FALSE(fs::exists(dir / "b"));
  fs::remove_all(dir);
}

TEST_CASE("ukmd-run refuses out-of-range numbers before anything runs") {
  const fs::path out = fs::temp_directory_path() / "ukmd-tools-range";
  fs::remove_all(out);
  for (const std::string args : {"--threads 100000", "--threads -1", "--seed -1", "--seed 18446744073709551616",
                                 "--seed 12x", "--motion-epochs -3", "--iterations 0", "--pose-level 6"}) {
    CAPTURE(args);
    CHECK(run("ukmd-run", "/nonexistent -o " + out.string() + " " + args) == 2);
    CHECK_FALSE(fs::exists(out));
  }
}

// Reproduced from the command line, where each run is its own process: a run stopped after
// iteration 0 and resumed trains its encoders to the same bits as an uninterrupted run.
TEST_CASE("ukmd-run: a resumed run writes the same checkpoints as an uninterrupted one") {
  const fs::path dir = fs::temp_directory_path() / "ukmd-tools-resume-bits";
  fs::remove_all(dir);
  REQUIRE(run("ukmd-gen", "--category laptop --count 4 --seed 2 -o " + (dir / "data").string()) == 0);
  const std::string in = (dir / "data" / "Laptop").string();
  const std::string sizes =
      " --iterations 2 --grouping-epochs 10 --grouping-points 32 --cluster-size 3 --targets 2"
      " --encoder-epochs 3 --motion-epochs 30 --threads 1 -q";
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "r").string() + sizes + " --stop-after 3") == 3);
  REQUIRE(run("ukmd-run", "--resume -o " + (dir / "r").string() + " --threads 1 -q") == 0);
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "u").string() + sizes) == 0);
  CHECK(compare_run(dir / "u", dir / "r", {"checkpoints"}) >= 8);  // config, grouping, 4 stages, 2 encoders
  fs::remove_all(dir);
}

// The thread count changes no bit of a run (the encoder's training included: Eigen's own
// threading, whose blocking followed the thread count, is off).
TEST_CASE("ukmd-run: 1 and 2 threads write the same checkpoints") {
  const fs::path dir = fs::temp_directory_path() / "ukmd-tools-threads";
  fs::remove_all(dir);
  REQUIRE(run("ukmd-gen", "--category laptop --count 4 --seed 1 -o " + (dir / "data").string()) == 0);
  const std::string in = (dir / "data" / "Laptop").string();
  const std::string sizes =
      " --iterations 2 --grouping-epochs 5 --grouping-points 32 --cluster-size 3 --targets 2"
      " --encoder-epochs 2 --motion-epochs 40 -q";
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "t1").string() + sizes + " --threads 1") == 0);
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "t2").string() + sizes + " --threads 2") == 0);
  CHECK(compare_run(dir / "t1", dir / "t2", {"checkpoints"}) >= 8);  // config, grouping, 4 stages, 2 encoders
  fs::remove_all(dir);
}

#ifdef UKMD_MPIEXEC
namespace {

// mpirun with N ranks: more ranks than cores allowed; as root, with the permission it asks for.
std::string mpirun(int np) {
  std::string cmd = std::string(UKMD_MPIEXEC) + " --oversubscribe -np " + std::to_string(np) + " ";
  if (geteuid() == 0) cmd += "--allow-run-as-root ";
  return cmd + (kBin / "ukmd-run").string() + " ";
}

int shell(const std::string& cmd) {
  const int st = std::system((cmd + " > /dev/null 2>&1").c_str());
  return WIFEXITED(st) ? WEXITSTATUS(st) : -1;
}

}  // namespace

TEST_CASE(
    "ukmd-run under MPI: 2 and 3 ranks write what one process writes, a dead rank ends the run, which resumes under "
    "another count") {
  const fs::path dir = fs::temp_directory_path() / "ukmd-tools-mpi";
  fs::remove_all(dir);
  REQUIRE(run("ukmd-gen", "--category laptop --count 4 --seed 1 -o " + (dir / "data").string()) == 0);
  const std::string in = (dir / "data" / "Laptop").string();
  const std::string sizes =
      " --iterations 2 --grouping-epochs 5 --grouping-points 32 --cluster-size 3 --targets 2"
      " --encoder-epochs 2 --motion-epochs 40 --threads 1 -q";
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "one").string() + sizes) == 0);
  for (int np : {2, 3}) {
    CAPTURE(np);
    const fs::path o = dir / ("np" + std::to_string(np));
    REQUIRE(shell(mpirun(np) + in + " -o " + o.string() + sizes) == 0);
    CHECK(compare_run(dir / "one", o, {"shapes", "checkpoints"}) >=
          4 + 8);  // 4 shapes; config, grouping, 4 stages, 2 encoders
  }
  // Pair pruning (8 joints, 3 candidates each) splits both grouping passes over the ranks: the
  // same outputs as one process, and not those of every pair.
  std::ofstream(dir / "prune.json") << R"({"grouping": {"candidates": 3}})";
  const std::string pruned = sizes + " --config " + (dir / "prune.json").string();
  REQUIRE(run("ukmd-run", in + " -o " + (dir / "one_pruned").string() + pruned) == 0);
  REQUIRE(shell(mpirun(3) + in + " -o " + (dir / "np3_pruned").string() + pruned) == 0);
  CHECK(compare_run(dir / "one_pruned", dir / "np3_pruned", {"shapes", "checkpoints"}) >= 4 + 8);
  CHECK(ukmd::pipeline::read_text_file(dir / "one_pruned" / "checkpoints" / "grouping.json") !=
        ukmd::pipeline::read_text_file(dir / "one" / "checkpoints" / "grouping.json"));
  // Rank 1 of 3 dies after the second checkpoint: the run ends (no rank waits on it) with a
  // failure status, and its checkpoints resume under 2 ranks to the same outputs.
  const fs::path c = dir / "crash";
  const int st =
      shell("timeout 120 " + mpirun(3) + in + " -o " + c.string() + sizes + " --stop-after 2 --test-crash-rank 1");
  CHECK(st != 0);
  CHECK(st != 124);  // not the timeout: nothing hung
  CHECK(fs::exists(c / "checkpoints" / "it0_rotation.json"));
  CHECK_FALSE(fs::exists(c / "shapes"));
  REQUIRE(shell(mpirun(2) + "--resume -o " + c.string() + " -q") == 0);
  CHECK(compare_run(dir / "one", c, {"shapes", "checkpoints"}) >= 4 + 8);
  // Every rank stopped by --stop-after (status 3), then resumed under 3 ranks.
  const fs::path h = dir / "stopped";
  CHECK(shell(mpirun(2) + in + " -o " + h.string() + sizes + " --stop-after 3") == 3);
  REQUIRE(shell(mpirun(3) + "--resume -o " + h.string() + " -q") == 0);
  CHECK(compare_run(dir / "one", h, {"shapes", "checkpoints"}) >= 4 + 8);
  fs::remove_all(dir);
}
#else
TEST_CASE("ukmd-run under MPI (not built)") { MESSAGE("skipped: ukmd-run was built without MPI (cmake/mpi.cmake)"); }
#endif
