#!/usr/bin/env bash
# The issue-6 bar on one scene: MEPT (`erpt` with manifoldPerturbation=true, Mitsuba's default
# perturbation set plus the manifold perturbation, as the issue's command line), the `mept`
# shorthand (the manifold perturbation only) and bdpt, each with the same wall-time budget and
# thread count, relative MSE against the reference (speculum diff), and the ratio to bdpt.
# Measures only; never fails on a number. Equal-time figures depend on the machine's load: run
# it on an otherwise idle machine and repeat with a few seeds (the water-caustic figures are
# dominated by the bias of the missing L S D S E caustic and by a few seed paths of very high
# weight, see the issue notes).
#
#   bench/equal_time/bar.sh [SCENE_NAME] [SIZE]     (default water-caustic 256x256)
#   env: SPECULUM (binary, default build/src/speculum), SHARED (default ../shared),
#        BAR_TIME (seconds, default 60), BAR_THREADS (default 2), BAR_SEEDS (default "0"),
#        BAR_DEPTH (maxDepth, default 9), OUT (default build/bench-bar)
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
name="${1:-water-caustic}"
size="${2:-256x256}"
bin="${SPECULUM:-$root/build/src/speculum}"
shared="${SHARED:-$root/../shared}"
out="${OUT:-$root/build/bench-bar}"
t="${BAR_TIME:-60}"; threads="${BAR_THREADS:-2}"; seeds="${BAR_SEEDS:-0}"; depth="${BAR_DEPTH:-9}"
scene="$shared/scenes/$name/scene.xml"; ref="$shared/refs/$name.exr"
if [ ! -x "$bin" ]; then echo "bar: no binary $bin"; exit 0; fi
if [ ! -f "$scene" ] || [ ! -f "$ref" ]; then echo "bar: $scene or $ref missing"; exit 0; fi
mkdir -p "$out"
configs=("erpt manifoldPerturbation=true" "mept" "bdpt")
for seed in $seeds; do
  declare -A rel=()
  for cfg in "${configs[@]}"; do
    read -r integ params <<< "$cfg"
    args=(--integrator "$integ" --set "maxDepth=$depth")
    for p in $params; do args+=(--set "$p"); done
    tag="$(echo "$cfg" | tr ' =' '__')_s$seed"
    "$bin" render "$scene" --size "$size" --threads "$threads" --time "$t" --seed "$seed" \
      "${args[@]}" -o "$out/$name-$tag.exr" > "$out/$name-$tag.log" 2>&1
    r="$("$bin" diff "$out/$name-$tag.exr" "$ref" 2>/dev/null | awk '/relMSE/ {print $2}')"
    rel["$cfg"]="${r:-nan}"
    walk="$(grep -h 'manifold perturbation:' "$out/$name-$tag.log" | sed 's/^[a-z]*: //')"
    echo "bar: $name seed $seed: $cfg: relMSE ${rel[$cfg]}${walk:+; $walk}"
  done
  awk -v a="${rel[erpt manifoldPerturbation=true]}" -v m="${rel[mept]}" -v b="${rel[bdpt]}" \
    'BEGIN { if (b > 0) printf "bar: ratios to bdpt: erpt+manifold %.3f, mept %.3f (bar: <= 0.5)\n", a / b, m / b }'
done
