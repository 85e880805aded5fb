#!/usr/bin/env bash
# The issue-6 bar on the project's own scenes (bench/scenes/*): every configuration renders each
# scene for the same wall time on the same thread count, one render after another, and is compared
# with a long reference; the ratio of each relMSE to bdpt's of the same run is printed. Measures
# only; never fails on a number.
#
# References (made only when missing, SLOW: REF_TIME seconds of wall time per scene): bdpt at
# maxDepth BAR_DEPTH, one thread, as two independent halves of REF_TIME/2 s each (seeds 1001 and
# 1002) averaged; the relMSE of one half against the other is printed, an estimate of the
# reference's own error (the average's relMSE against the truth is about a quarter of it) to
# read the bar's figures against. REF_JOBS=2 renders the two halves at the same time.
# With two or more seeds it also prints, per configuration, the mean relMSE between its renders
# of different seeds and that mean's ratio to bdpt's: the variance part of the bar, free of the
# reference's own noise (the mean ratios show the bias part).
#
#   bench/equal_time/unseen.sh [--refs-only] [SCENE_NAME ...]
#       (default: caustic-through-glass glass-of-water glossy-chain)
#   env: SPECULUM (binary, default build/src/speculum), REFS (default build/refs),
#        REF_TIME (default 900), REF_JOBS (1 or 2, default 1), BAR_TIME (default 60),
#        BAR_THREADS (default 2), BAR_SEEDS (default "0"), BAR_DEPTH (maxDepth, default 10),
#        BAR_CONFIGS (';'-separated, default below), OUT (default build/bench-unseen)
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
refs_only=0
if [ "${1:-}" = "--refs-only" ]; then refs_only=1; shift; fi
names=("$@")
[ ${#names[@]} -eq 0 ] && names=(caustic-through-glass glass-of-water glossy-chain)
bin="${SPECULUM:-$root/build/src/speculum}"
refs="${REFS:-$root/build/refs}"
out="${OUT:-$root/build/bench-unseen}"
t="${BAR_TIME:-60}"; threads="${BAR_THREADS:-2}"; seeds="${BAR_SEEDS:-0}"; depth="${BAR_DEPTH:-10}"
ref_time="${REF_TIME:-900}"; ref_jobs="${REF_JOBS:-1}"
IFS=';' read -r -a configs <<< "${BAR_CONFIGS:-bdpt;erpt manifoldPerturbation=true;mept;path;mlt}"
if [ ! -x "$bin" ]; then echo "unseen: no binary $bin"; exit 0; fi
mkdir -p "$refs" "$out"

# Averages two images of the same size (through PFM, which speculum convert reads and writes).
average_images() { # a.exr b.exr out.exr
  local tmp; tmp="$(mktemp -d)"
  "$bin" convert "$1" "$tmp/a.pfm" > /dev/null && "$bin" convert "$2" "$tmp/b.pfm" > /dev/null &&
  python3 - "$tmp/a.pfm" "$tmp/b.pfm" "$tmp/m.pfm" <<'PY' && "$bin" convert "$tmp/m.pfm" "$3" > /dev/null
import struct, sys
def read(p):
    f = open(p, 'rb'); kind = f.readline().strip(); w, h = map(int, f.readline().split())
    scale = float(f.readline()); end = '<' if scale < 0 else '>'
    n = w * h * (3 if kind == b'PF' else 1)
    return kind, w, h, scale, struct.unpack(end + 'f' * n, f.read(4 * n)), end
ka, w, h, s, a, e = read(sys.argv[1]); kb, wb, hb, _, b, eb = read(sys.argv[2])
assert (ka, w, h) == (kb, wb, hb), 'sizes differ'
m = [0.5 * (x + y) for x, y in zip(a, b)]
with open(sys.argv[3], 'wb') as f:
    f.write(ka + b'\n%d %d\n%s\n' % (w, h, b'-1.0' if e == '<' else b'1.0'))
    f.write(struct.pack(e + 'f' * len(m), *m))
PY
  local rc=$?; rm -rf "$tmp"; return $rc
}

# The reference of one scene, made when missing.
make_reference() { # name
  local name="$1" scene="$root/bench/scenes/$1/scene.xml" ref="$refs/$1.exr" half=$(( ref_time / 2 ))
  [ -f "$ref" ] && return 0
  echo "unseen: $name: making the reference (bdpt maxDepth=$depth, 2 x $half s on 1 thread)"
  local pids=()
  for s in 1001 1002; do
    "$bin" render "$scene" --integrator bdpt --set "maxDepth=$depth" --threads 1 --time "$half" \
      --seed "$s" -q -o "$refs/$name-half$s.exr" > "$refs/$name-half$s.log" 2>&1 &
    pids+=($!)
    [ "$ref_jobs" -ge 2 ] || wait "${pids[-1]}"
  done
  wait "${pids[@]}"
  echo "unseen: $name: half against half: relMSE $("$bin" diff "$refs/$name-half1001.exr" \
    "$refs/$name-half1002.exr" | awk '/^relMSE/ {print $2}') (the average's own relMSE is about 1/4 of it)"
  average_images "$refs/$name-half1001.exr" "$refs/$name-half1002.exr" "$ref" ||
    echo "unseen: $name: averaging the halves failed"
}

for name in "${names[@]}"; do
  if [ ! -f "$root/bench/scenes/$name/scene.xml" ]; then echo "unseen: no scene $name"; continue; fi
  make_reference "$name"
done
[ "$refs_only" -eq 1 ] && exit 0

echo "unseen: load before the bar: $(uptime)"
for name in "${names[@]}"; do
  scene="$root/bench/scenes/$name/scene.xml"; ref="$refs/$name.exr"
  [ -f "$ref" ] || { echo "unseen: $name: no reference"; continue; }
  for seed in $seeds; do
    declare -A rel=() trim=()
    for cfg in "${configs[@]}"; do
      read -r integ params <<< "$cfg"
      args=(--integrator "$integ" --set "maxDepth=$depth")
      for p in $params; do args+=(--set "$p"); done
      tag="$(echo "$cfg" | tr ' =' '__')_s$seed"
      "$bin" render "$scene" --threads "$threads" --time "$t" --seed "$seed" \
        "${args[@]}" -o "$out/$name-$tag.exr" > "$out/$name-$tag.log" 2>&1
      d="$("$bin" diff "$out/$name-$tag.exr" "$ref" 2>/dev/null)"
      rel["$cfg"]="$(awk '/^relMSE/ {print $2}' <<< "$d")"; rel["$cfg"]="${rel[$cfg]:-nan}"
      trim["$cfg"]="$(awk '/^trimmed/ {print $2}' <<< "$d")"; trim["$cfg"]="${trim[$cfg]:-nan}"
      mr="$(awk '/^mean ratio/ {print $3}' <<< "$d")"
      walk="$(grep -h 'manifold perturbation:' "$out/$name-$tag.log" | sed 's/^[a-z]*: //' | head -1)"
      echo "unseen: $name seed $seed: $cfg: relMSE ${rel[$cfg]} trimmed ${trim[$cfg]} mean ratio ${mr:-nan}${walk:+; $walk}"
    done
    for cfg in "${configs[@]}"; do
      awk -v n="$name" -v s="$seed" -v c="$cfg" -v a="${rel[$cfg]}" -v b="${rel[bdpt]:-nan}" \
        -v ta="${trim[$cfg]}" -v tb="${trim[bdpt]:-nan}" \
        'BEGIN { if (b > 0 && tb > 0) printf "unseen: %s seed %s: %-30s ratio to bdpt %.3f, trimmed %.3f\n", n, s, c, a / b, ta / tb }'
    done
    unset rel trim
  done
  # Without the reference: the relMSE of two renders of the same configuration with different
  # seeds is about twice the variance part of one render's, whatever the reference's own
  # noise (its bias part shows in the mean ratios above). Mean over the seed pairs, and the
  # ratio to bdpt's.
  read -r -a seed_list <<< "$seeds"
  if [ "${#seed_list[@]}" -ge 2 ]; then
    declare -A pair=()
    for cfg in "${configs[@]}"; do
      tag="$(echo "$cfg" | tr ' =' '__')"; sum=0; cnt=0
      for ((i = 0; i < ${#seed_list[@]}; ++i)); do
        for ((j = i + 1; j < ${#seed_list[@]}; ++j)); do
          r="$("$bin" diff "$out/$name-${tag}_s${seed_list[i]}.exr" \
            "$out/$name-${tag}_s${seed_list[j]}.exr" 2>/dev/null | awk '/^relMSE/ {print $2}')"
          [ -n "$r" ] && { sum="$(awk -v a="$sum" -v b="$r" 'BEGIN { print a + b }')"; cnt=$((cnt + 1)); }
        done
      done
      pair["$cfg"]="$(awk -v a="$sum" -v n="$cnt" 'BEGIN { if (n > 0) print a / n; else print "nan" }')"
    done
    for cfg in "${configs[@]}"; do
      awk -v n="$name" -v c="$cfg" -v a="${pair[$cfg]}" -v b="${pair[bdpt]:-nan}" \
        'BEGIN { printf "unseen: %s: %-30s seed pairs relMSE %s", n, c, a; if (b > 0) printf ", ratio to bdpt %.3f", a / b; printf "\n" }'
    done
    unset pair
  fi
done
echo "unseen: load after the bar: $(uptime)"
