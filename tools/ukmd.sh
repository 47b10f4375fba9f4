#!/usr/bin/env bash
# ukmd set-up and entry point. On a fresh Debian 12 machine (as root) it installs the Debian
# packages the project needs when any is missing, configures, builds, then:
#   tools/ukmd.sh demo   runs the main job on the embedded demo
#   tools/ukmd.sh test   runs the whole test suite (what .ci/run calls): the release build's,
#                        then the debug build's (clang, AddressSanitizer + UBSan), whose
#                        suite also runs each libFuzzer target for 20 s (ctest label fuzz)
#   tools/ukmd.sh build  only builds
# Environment: UKMD_PRESET (release | portable | debug; default release) for build and demo,
# UKMD_TEST_PRESETS (default "release debug") for test, UKMD_JOBS.
set -euo pipefail
root=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
cd "$root"
preset=${UKMD_PRESET:-release}
jobs=${UKMD_JOBS:-$(nproc)}

packages=(build-essential cmake libeigen3-dev libembree-dev libnanoflann-dev libfmt-dev
  doctest-dev libbenchmark-dev nlohmann-json3-dev libcli11-dev libstb-dev liburdfdom-tools
  clang-14 libclang-rt-14-dev libomp-14-dev libfuzzer-14-dev clang-format-14)
# Optional: MuJoCo for ukmd-simcheck, Open MPI for ukmd-run on several ranks; without one, its
# tool (or MPI build) and tests are skipped, saying so.
optional_packages=(libmujoco-dev openmpi-bin libopenmpi-dev)

ensure_packages() {
  local missing=() p
  for p in "${packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "ukmd: installing ${missing[*]}"
    if [ "$(id -u)" -ne 0 ]; then
      echo "ukmd: missing packages need root: apt-get install ${missing[*]}" >&2
      exit 1
    fi
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${missing[@]}" >/dev/null
  fi
  for p in "${optional_packages[@]}"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" && continue
    if [ "$(id -u)" -eq 0 ] && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "$p" >/dev/null 2>&1; then
      echo "ukmd: installed $p"
    else
      echo "ukmd: $p could not be installed; the tool that needs it (ukmd-simcheck, or ukmd-run's MPI build) and its tests are skipped" >&2
    fi
  done
}

build() {
  ensure_packages
  cmake --preset "${1:-$preset}" >/dev/null
  cmake --build --preset "${1:-$preset}" -j "$jobs"
}

case "${1:-}" in
  build) build ;;
  demo)
    build
    shift
    # the whole method, unsupervised, on 6 synthetic laptops: run, evaluate, print the table
    exec "build/$preset/tools/ukmd-run" --demo -o "${UKMD_DEMO_OUT:-/tmp/ukmd-run-demo}" "$@"
    ;;
  test)
    for test_preset in ${UKMD_TEST_PRESETS:-release debug}; do
      echo "ukmd: the $test_preset build's suite"
      build "$test_preset"
      ctest --preset "$test_preset" -j "$jobs"
    done
    ;;
  *)
    echo "usage: tools/ukmd.sh demo|test|build" >&2
    exit 2
    ;;
esac
