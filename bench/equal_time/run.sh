#!/usr/bin/env bash
# Runs `speculum compare` over bench/equal_time/scenes.conf and writes one report per scene
# under OUT (default build/bench-equal-time/) plus OUT/index.html linking them. Like the other
# benchmarks it measures and never fails on a number: a scene whose reference or file is missing,
# or whose comparison fails, is reported and skipped.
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

time_s=5; snapshots=3; repeat=1; threads=0; integrators="path"
scenes=()
while read -r key rest; do
  case "$key" in
    ''|'#'*) ;;
    time) time_s="$rest" ;;
    snapshots) snapshots="$rest" ;;
    repeat) repeat="$rest" ;;
    threads) threads="$rest" ;;
    integrators) integrators="$rest" ;;
    scene) scenes+=("$rest") ;;
    *) echo "equal_time: $conf: unknown setting '$key'"; exit 0 ;;
  esac
done < "$conf"
time_s="${BENCH_TIME:-$time_s}"

mkdir -p "$out"
summary="$out/index.html"
{
  echo '<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>Equal-time bench</title>'
  echo '<style>body{font-family:system-ui,sans-serif;margin:1.5em}td,th{border:1px solid #ccc;padding:3px 8px}table{border-collapse:collapse}</style></head><body>'
  echo "<h1>Equal-time comparisons</h1><p>Budget ${time_s} s per render, ${snapshots} snapshots, ${repeat} repetition(s), integrators <code>${integrators}</code>.</p><table><tr><th>scene</th><th>status</th></tr>"
} > "$summary"

for entry in "${scenes[@]}"; do
  read -r name params <<< "$entry"
  if [ -n "${BENCH_SCENES:-}" ] && [[ " $BENCH_SCENES " != *" $name "* ]]; then continue; fi
  scene="$shared/scenes/$name/scene.xml"
  ref="$shared/refs/$name.exr"
  if [ ! -f "$scene" ] || [ ! -f "$ref" ]; then
    echo "equal_time: $name: scene or reference missing; skipped"
    echo "<tr><td>$name</td><td>missing</td></tr>" >> "$summary"
    continue
  fi
  # Append the scene's parameters to every configuration.
  spec=""
  IFS=';' read -ra configs <<< "$integrators"
  for c in "${configs[@]}"; do
    spec+="${spec:+;}$c${params:+ $params}"
  done
  echo "== $name: $spec"
  if "$bin" compare "$scene" --ref "$ref" --time "$time_s" --snapshots "$snapshots" \
       --repeat "$repeat" --threads "$threads" --integrators "$spec" -q -o "$out/$name"; then
    echo "<tr><td><a href=\"$name/index.html\">$name</a></td><td>ok</td></tr>" >> "$summary"
  else
    echo "equal_time: $name: compare failed (see above); skipped"
    echo "<tr><td>$name</td><td>failed</td></tr>" >> "$summary"
  fi
done
echo "</table></body></html>" >> "$summary"
echo "equal_time: reports in $out (open $summary)"
exit 0
