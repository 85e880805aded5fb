#!/usr/bin/env bash
# Equal-time variance without a reference: every configuration renders the scene twice with
# different seeds (100r+1 and 100r+2 in round r), for the same wall time on the same thread
# count, and the relMSE of one render against the other (about twice the configuration's relative
# variance; a bias common to both is invisible) is printed with its trimmed value, the seed
# samples per pixel, and the ratio to the first configuration of the same round. Rounds run one
# after another, each rendering every configuration in turn, so slow drifts of the machine's load
# hit every configuration alike. Measures only; never fails on a number.
#
#   bench/equal_time/pairs.sh SCENE.xml 'CONFIG;CONFIG;...'
#       a CONFIG is an integrator name followed by name=value settings, e.g.
#       'bdpt;erpt manifoldPerturbation=true;erpt manifoldPerturbation=true chainLength=25'
#   env: SPECULUM (binary, default build/src/speculum), PAIR_TIME (s, default 30),
#        PAIR_THREADS (default 2), PAIR_ROUNDS (default 3), PAIR_SIZE (WxH, default: the
#        scene's), OUT (default build/bench-pairs)
set -uo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
if [ $# -lt 2 ]; then sed -n '2,15p' "$0"; exit 0; fi
scene="$1"
IFS=';' read -r -a configs <<< "$2"
bin="${SPECULUM:-$root/build/src/speculum}"
t="${PAIR_TIME:-30}"; threads="${PAIR_THREADS:-2}"; rounds="${PAIR_ROUNDS:-3}"
out="${OUT:-$root/build/bench-pairs}"
if [ ! -x "$bin" ]; then echo "pairs: no binary $bin"; exit 0; fi
if [ ! -f "$scene" ]; then echo "pairs: no scene $scene"; exit 0; fi
name="$(basename "$(dirname "$scene")")"
mkdir -p "$out"
size_args=()
[ -n "${PAIR_SIZE:-}" ] && size_args=(--size "$PAIR_SIZE")

printf '%-6s %-60s %10s %10s %8s %8s %8s\n' round config relMSE trimmed spp ratio trim_ratio
declare -A logsum=() logsum_t=() count=()
for r in $(seq 1 "$rounds"); do
  base="" base_t=""
  for cfg in "${configs[@]}"; do
    read -r integ params <<< "$cfg"
    args=(--integrator "$integ")
    for p in $params; do args+=(--set "$p"); done
    tag="$(echo "$cfg" | tr ' =' '__')"
    imgs=() spp=()
    for s in $(( 100 * r + 1 )) $(( 100 * r + 2 )); do
      f="$out/$name-$tag-s$s"
      "$bin" render "$scene" "${size_args[@]}" --threads "$threads" --time "$t" --seed "$s" \
        "${args[@]}" -o "$f.exr" > "$f.log" 2>&1 || echo "pairs: render failed: $f.log"
      imgs+=("$f.exr")
      spp+=("$(grep -ho '[0-9.]* spp' "$f.log" | tail -1 | awk '{print $1}')")
    done
    d="$("$bin" diff "${imgs[0]}" "${imgs[1]}" 2>/dev/null)"
    rel="$(awk '/^relMSE/ {print $2}' <<< "$d")"
    trim="$(awk '/^trimmed/ {print $2}' <<< "$d")"
    [ -z "$base" ] && base="$rel" base_t="$trim"
    ratio="$(awk -v a="$rel" -v b="$base" 'BEGIN { if (b > 0 && a != "") printf "%.3f", a / b; else print "nan" }')"
    tratio="$(awk -v a="$trim" -v b="$base_t" 'BEGIN { if (b > 0 && a != "") printf "%.3f", a / b; else print "nan" }')"
    printf '%-6s %-60s %10s %10s %8s %8s %8s\n' "$r" "$cfg" "${rel:-nan}" "${trim:-nan}" \
      "${spp[0]:-?}/${spp[1]:-?}" "$ratio" "$tratio"
    if [ "$ratio" != nan ] && [ "$tratio" != nan ]; then
      logsum["$cfg"]="$(awk -v s="${logsum["$cfg"]:-0}" -v x="$ratio" 'BEGIN { print s + log(x) }')"
      logsum_t["$cfg"]="$(awk -v s="${logsum_t["$cfg"]:-0}" -v x="$tratio" 'BEGIN { print s + log(x) }')"
      count["$cfg"]=$(( ${count["$cfg"]:-0} + 1 ))
    fi
  done
done
echo "geometric mean of the ratios to '${configs[0]}' over the rounds (plain / trimmed):"
for cfg in "${configs[@]}"; do
  n="${count["$cfg"]:-0}"
  [ "$n" -gt 0 ] || continue
  awk -v c="$cfg" -v a="${logsum["$cfg"]}" -v b="${logsum_t["$cfg"]}" -v n="$n" \
    'BEGIN { printf "  %-60s %.3f / %.3f (%d rounds)\n", c, exp(a / n), exp(b / n), n }'
done
