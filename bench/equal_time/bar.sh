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
#        BAR_DEPTH (maxDepth, default 9), OUT (default build/bench-bar),
#        BAR_CONFIGS (';'-separated "integrator p=v ...", default the three above; the ratio
#        lines need erpt manifoldPerturbation=true, mept and bdpt among them),
#        BAR_EXCLUDE (pixel rectangles X,Y,W,H, space-separated, also left out of a second
#        relMSE figure; default on water-caustic: the 5x5 pixels around the light and around
#        its two mirror images (in the water, and at 119-120, 66-67), where the reference is
#        known to be wrong, see bench/README.md)
#
# Also prints the relMSE "excluding" those rectangles (speculum diff --exclude).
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
IFS=';' read -r -a configs <<< "${BAR_CONFIGS:-erpt manifoldPerturbation=true;mept;bdpt}"
default_exclude=""
[ "$name" = water-caustic ] && [ "$size" = 256x256 ] && default_exclude="125,18,5,5 104,51,5,5 117,64,5,5"
exclude_args=()
for r in ${BAR_EXCLUDE-$default_exclude}; do exclude_args+=(--exclude "$r"); done
for seed in $seeds; do
  declare -A rel=() exc=()
  for cfg in "${configs[@]}"; do
    read -r integ params <<< "$cfg"
    args=(--integrator "$integ" --set "maxDepth=$depth")
    for p in $params; do args+=(--set "$p"); done
    tag="$(echo "$cfg" | tr ' =' '__')_s$seed"
    "$bin" render "$scene" --size "$size" --threads "$threads" --time "$t" --seed "$seed" \
      "${args[@]}" -o "$out/$name-$tag.exr" > "$out/$name-$tag.log" 2>&1
    d="$("$bin" diff "$out/$name-$tag.exr" "$ref" "${exclude_args[@]}" 2>/dev/null)"
    r="$(awk '/^relMSE/ {print $2}' <<< "$d")"
    rel["$cfg"]="${r:-nan}"
    x="$(awk '/^excluding/ {print $2}' <<< "$d")"
    exc["$cfg"]="${x:-nan}"
    walk="$(grep -h 'manifold perturbation:' "$out/$name-$tag.log" | sed 's/^[a-z]*: //')"
    echo "bar: $name seed $seed: $cfg: relMSE ${rel[$cfg]}${x:+ (excluding ${BAR_EXCLUDE-$default_exclude}: $x)}${walk:+; $walk}"
  done
  awk -v a="${rel[erpt manifoldPerturbation=true]}" -v m="${rel[mept]}" -v b="${rel[bdpt]}" \
    'BEGIN { if (b > 0) printf "bar: ratios to bdpt: erpt+manifold %.3f, mept %.3f (bar: <= 0.5)\n", a / b, m / b }'
  if [ ${#exclude_args[@]} -gt 0 ]; then
    awk -v a="${exc[erpt manifoldPerturbation=true]}" -v m="${exc[mept]}" -v b="${exc[bdpt]}" \
      'BEGIN { if (b > 0) printf "bar: ratios to bdpt, excluding: erpt+manifold %.3f, mept %.3f\n", a / b, m / b }'
  fi
  unset rel exc
done
