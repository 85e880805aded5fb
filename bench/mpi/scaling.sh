#!/usr/bin/env bash
# MPI scaling efficiency from 1 to 2 ranks, one thread each (issue 11): renders the same image
# (same scene, seed and sample count) with `speculum render` in one process and with
# `mpirun -n 2`, and reports efficiency = T1 / (2 T2), where T is the render time rank 0 prints
# (scene loading and MPI start-up excluded; the wall-clock ratio with them is printed too).
# 1.0 = perfect scaling. Measured on this machine, so other load distorts it (the script runs each
# configuration REPEAT times and keeps the fastest, and also prints the CPU-time ratio, which
# load does not change). Never fails on a timing.
#
#   SPECULUM=build/src/speculum bash bench/mpi/scaling.sh
# Environment: SPECULUM (binary), SCENE (default scenes/default/scene.xml), SIZE (160x120),
# SPP (64 for path/bdpt; mutations per pixel for the Markov chain integrators),
# INTEGRATORS ("path bdpt mlt"), REPEAT (2).
set -euo pipefail
cd "$(dirname "$0")/../.."
SPECULUM=${SPECULUM:-build/src/speculum}
SCENE=${SCENE:-scenes/default/scene.xml}
SIZE=${SIZE:-160x120}
SPP=${SPP:-64}
INTEGRATORS=${INTEGRATORS:-path bdpt mlt}
REPEAT=${REPEAT:-2}
OUT=${OUT:-$(mktemp -d)}
export OMPI_ALLOW_RUN_AS_ROOT=${OMPI_ALLOW_RUN_AS_ROOT:-1}
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=${OMPI_ALLOW_RUN_AS_ROOT_CONFIRM:-1}
command -v mpirun >/dev/null || { echo "bench-mpi: no mpirun (install openmpi-bin)"; exit 0; }

calc() { awk "BEGIN { print $1 }"; }

# Runs "$@" REPEAT times; prints "<render seconds> <wall seconds> <cpu seconds>" of the run with
# the shortest render time (cpu: user + system of all processes, MPI start-up included).
best() {
    local best_r="" best_w="" best_c=""
    for _ in $(seq "$REPEAT"); do
        local log t r w c
        log=$({ TIMEFORMAT='TIMES %R %U %S'; time "$@"; } 2>&1) ||
            { echo "bench-mpi: failed: $*" >&2; echo "$log" >&2; exit 1; }
        r=$(echo "$log" | sed -n 's/.* in \([0-9.]*\) s.*wrote.*/\1/p' | tail -1)
        t=$(echo "$log" | grep '^TIMES' | tail -1)
        w=$(echo "$t" | awk '{ print $2 }')
        c=$(echo "$t" | awk '{ print $3 + $4 }')
        if [ -z "$best_r" ] || [ "$(calc "$r < $best_r")" = 1 ]; then
            best_r=$r; best_w=$w; best_c=$c
        fi
    done
    echo "$best_r $best_w $best_c"
}

printf "%-8s %9s %9s %9s %11s %10s %9s\n" integrator "T1 (s)" "T2 (s)" speed-up efficiency "wall eff." "CPU 1/2"
for integ in $INTEGRATORS; do
    args=(render "$SCENE" --integrator "$integ" --size "$SIZE" --spp "$SPP" --threads 1 --seed 1)
    read -r r1 w1 c1 < <(best "$SPECULUM" "${args[@]}" -o "$OUT/${integ}_1.exr")
    read -r r2 w2 c2 < <(best mpirun --oversubscribe --bind-to none -n 2 "$SPECULUM" "${args[@]}" \
                                  -o "$OUT/${integ}_2.exr")
    printf "%-8s %9.3f %9.3f %9.3f %11.3f %10.3f %9.3f\n" "$integ" "$r1" "$r2" "$(calc "$r1 / $r2")" \
        "$(calc "$r1 / (2 * $r2)")" "$(calc "$w1 / (2 * $w2)")" "$(calc "$c1 / $c2")"
done
echo "(efficiency = T1 / (2 T2), T = render time rank 0 reports; wall eff. the same with loading"
echo " and MPI start-up; CPU 1/2 = CPU seconds of the 1-rank run / of the 2-rank job: 1 = the"
echo " ranks together do no more work than one process, independent of other load."
echo " $(nproc) cores on this machine, load average $(cut -d' ' -f1 /proc/loadavg))"
