#!/usr/bin/env bash
# The fuzz targets' corpora and runs (ctest label `fuzz`, debug preset):
#   fuzz.sh corpus <tools dir> <fuzz_seeds> <shared data dir> <corpus root>
#       seed corpora: a synthetic collection written by ukmd-gen (OBJ, mobility/result/meta
#       JSON), the small files of the shared PartNet-Mobility data when present, and what
#       fuzz_seeds (seeds.cpp) writes through the writers: checkpoints, shape results, a state
#   fuzz.sh run <fuzzer> <corpus dir> <seconds> <artifacts dir> [runs]
#       runs one target for <seconds>, or for [runs] inputs with <seconds> as a cap; a finding
#       fails the run and is left in <artifacts dir>. libFuzzer's seed is UKMD_FUZZ_SEED
#       (default 1; 0 = random). A seed and a count of inputs repeat a run exactly, given the
#       same binary, when address randomisation is off (libFuzzer's comparison hints carry
#       addresses), so the run goes under `setarch -R` where the machine allows it.
set -euo pipefail
max_len=65536

# copy_small <dest> <files...>: each file up to max_len bytes, named by its path's hash so
# files of the same name from different folders do not collide.
copy_small() {
  local dest=$1 f
  shift
  mkdir -p "$dest"
  for f in "$@"; do
    [ -f "$f" ] && [ "$(stat -c %s "$f")" -le "$max_len" ] || continue
    cp "$f" "$dest/$(printf '%s' "$f" | md5sum | cut -c1-16)"
  done
}

corpus() {
  local tools=$1 seeds=$2 shared=$3 root=$4
  rm -rf "$root"
  mkdir -p "$root"
  work=$(mktemp -d)  # global: the EXIT trap reads it
  trap 'rm -rf "$work"' EXIT
  "$tools/ukmd-gen" --category all --count 3 --seed 1 -o "$work/data" >/dev/null
  "$seeds" "$root"
  copy_small "$root/obj" "$work"/data/*/*/textured_objs/*.obj
  copy_small "$root/shape_json" "$work"/data/*/*/*.json
  if [ -d "$shared" ]; then
    # every 7th object: all categories, a corpus that loads in seconds
    local dirs=() i=0 d
    for d in "$shared"/*/*/; do
      [ $((i++ % 7)) -eq 0 ] && dirs+=("$d")
    done
    for d in "${dirs[@]}"; do
      copy_small "$root/shape_json" "$d"mobility_v2.json "$d"result.json "$d"meta.json
      copy_small "$root/obj" $(ls -S "$d"textured_objs/*.obj | tail -n 2)
    done
  else
    echo "fuzz corpus: no shared data at $shared, synthetic seeds only"
  fi
  for d in "$root"/*/; do echo "fuzz corpus: $(basename "$d") $(ls "$d" | wc -l) files"; done
}

run() {
  local fuzzer=$1 dir=$2 seconds=$3 artifacts=$4 runs=${5:--1}
  mkdir -p "$dir" "$artifacts"
  # New inputs go to a scratch copy, so every run starts from the same seeds.
  scratch=$(mktemp -d)  # global: the EXIT trap reads it
  trap 'rm -rf "$scratch"' EXIT
  local norandom=()
  setarch "$(uname -m)" -R true 2>/dev/null && norandom=(setarch "$(uname -m)" -R)
  "${norandom[@]}" "$fuzzer" "$scratch" "$dir" -reload=0 -max_total_time="$seconds" -runs="$runs" -max_len="$max_len" -rss_limit_mb=2048 \
    -timeout=20 -seed="${UKMD_FUZZ_SEED:-1}" -print_final_stats=1 -artifact_prefix="$artifacts/"
}

case "${1:-}" in
  corpus) shift; corpus "$@" ;;
  run) shift; run "$@" ;;
  *) echo "usage: fuzz.sh corpus|run ..." >&2; exit 2 ;;
esac
