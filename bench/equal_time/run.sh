#!/usr/bin/env bash
# Runs `speculum compare` over bench/equal_time/scenes.conf: one comparison of every
# configuration on every scene, written as one report under OUT (default build/bench-equal-time/):
# OUT/index.html (an index of the scenes, then a section per scene), results.json, results.csv,
# and the images in OUT/<scene>/. Like the other benchmarks it measures and never fails on a
# number: a scene whose file or reference is missing is reported and left out, a configuration
# whose integrator the binary does not implement is left out with a message (--skip-unknown), and
# a scene or configuration that fails is reported in the page. Ctrl-C stops it: the report of the
# runs that completed is written (marked incomplete) and the script exits 130.
#
#   bench/equal_time/run.sh [CONF]
#   env: SPECULUM (the binary, default build/src/speculum), SHARED (default ../shared),
#        OUT, BENCH_TIME (overrides `time`), BENCH_SCENES (space-separated subset)
set -uo pipefail

here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
conf="${1:-$here/scenes.conf}"
bin="${SPECULUM:-$root/build/src/speculum}"
shared="${SHARED:-$root/../shared}"
out="${OUT:-$root/build/bench-equal-time}"

if [ ! -x "$bin" ]; then echo "equal_time: no binary $bin (build it first)"; exit 0; fi
if [ ! -d "$shared/scenes" ] || [ ! -d "$shared/refs" ]; then
  echo "equal_time: $shared/scenes or $shared/refs not found; nothing to run"; exit 0
fi
shared="$(cd "$shared" && pwd)"

time_s=5; snapshots=3; repeat=1; threads=0
configs=(); scenes=()
n=0
while IFS= read -r line || [ -n "$line" ]; do
  n=$((n + 1))
  line="${line%%#*}"
  read -r key rest <<< "$line"
  case "$key" in
    '') ;;
    time) time_s="$rest" ;;
    snapshots) snapshots="$rest" ;;
    repeat) repeat="$rest" ;;
    threads) threads="$rest" ;;
    integrator) configs+=("$rest") ;;
    # Older form: every configuration on one line, ';' between them.
    integrators) IFS=';' read -ra more <<< "$rest"; configs+=("${more[@]}") ;;
    scene) scenes+=("$rest") ;;
    *) echo "equal_time: $conf:$n: unknown setting '$key'"; exit 0 ;;
  esac
done < "$conf"
time_s="${BENCH_TIME:-$time_s}"
if [ ${#configs[@]} -eq 0 ]; then echo "equal_time: $conf: no 'integrator' lines"; exit 0; fi

mkdir -p "$out"
list="$out/scenes.txt"
: > "$list"
count=0
for entry in "${scenes[@]}"; do
  read -r name params <<< "$entry"
  if [ -n "${BENCH_SCENES:-}" ] && [[ " $BENCH_SCENES " != *" $name "* ]]; then continue; fi
  scene="$shared/scenes/$name/scene.xml"
  ref="$shared/refs/$name.exr"
  if [ ! -f "$scene" ] || [ ! -f "$ref" ]; then
    echo "equal_time: $name: scene or reference missing; left out"
    continue
  fi
  echo "$scene $ref $params" >> "$list"
  count=$((count + 1))
done
if [ "$count" -eq 0 ]; then echo "equal_time: no scene to run"; exit 0; fi

spec=""
for c in "${configs[@]}"; do
  c="$(echo "$c" | xargs)"
  [ -n "$c" ] && spec+="${spec:+;}$c"
done
echo "equal_time: $count scene(s), ${time_s} s per render, ${snapshots} snapshots, ${repeat} repetition(s)"
echo "equal_time: configurations: $spec"
"$bin" compare --scenes "$list" --integrators "$spec" --skip-unknown --time "$time_s" \
  --snapshots "$snapshots" --repeat "$repeat" --threads "$threads" -q -o "$out"
status=$?
case "$status" in
  0) echo "equal_time: report in $out/index.html" ;;
  130) echo "equal_time: interrupted; the report of the completed runs is in $out/index.html"; exit 130 ;;
  *) echo "equal_time: compare exited with status $status (failed scenes or configurations are" \
          "described in $out/index.html when it was written)" ;;
esac
exit 0
