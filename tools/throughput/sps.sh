#!/usr/bin/env bash
# Samples per second of `path` against Mitsuba 3 llvm on sdg (α = 1e-2, 200×150) and the closed
# Cornell box (128×128), 2 threads, equal settings (the scene files' integrator, sampler and
# filter): baseline bslc (A), candidate bslc (B) and Mitsuba (M) run alternately, ROUNDS times.
#
# Usage: tools/throughput/sps.sh A_BIN B_BIN [ROUNDS]
#
# bslc wall = its printed render time (passes only); bslc CPU = user + sys of the whole process
# (scene load and output included, so slightly against bslc). Mitsuba: a warm render after the
# JIT compile (tools/throughput/mitsuba_sps.py). Prints B/A, A/M and B/M per round, wall and per
# CPU-second, with the 1-minute load average after each run.
set -u
A=$1
B=$2
R=${3:-3}
root=$(cd "$(dirname "$0")/../.." && pwd)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sdg=$root/scenes/sdg-mirror-caustic/scene.xml
cbox=$root/scenes/mitsuba3-cbox/cbox.xml

run_bslc() { # bin scene spp args... -> "wall cpu"
    local bin=$1 sc=$2 spp=$3
    shift 3
    /usr/bin/time -f "CPU %U %S" -o "$tmp/time" "$bin" render "$sc" --spp "$spp" --threads 2 \
        --integrator path -o "$tmp/img.exr" "$@" >"$tmp/out" 2>&1
    local t c
    t=$(head -1 "$tmp/out" | sed -E 's/.* in ([0-9.]+) s.*/\1/')
    c=$(awk '/^CPU/{print $2+$3}' "$tmp/time")
    echo "$t $c"
}

for r in $(seq 1 "$R"); do
    for case in sdg cbox; do
        if [ $case = sdg ]; then
            sc=$sdg; spp=48; px=30000; margs="mirror_alpha=0.01 resx=200 resy=150"
            args=(-D mirror_alpha=0.01 --res 200x150)
        else
            sc=$cbox; spp=64; px=16384; margs="res=128"
            args=(--res 128x128)
        fi
        a=$(run_bslc "$A" "$sc" $spp "${args[@]}"); la=$(cut -d' ' -f1 /proc/loadavg)
        b=$(run_bslc "$B" "$sc" $spp "${args[@]}"); lb=$(cut -d' ' -f1 /proc/loadavg)
        # shellcheck disable=SC2086
        m=$(python3 "$root/tools/throughput/mitsuba_sps.py" "$sc" 256 2 $margs 2>/dev/null | tail -1)
        lm=$(cut -d' ' -f1 /proc/loadavg)
        python3 - "$a" "$b" "$m" "$r $case" "$la/$lb/$lm" $((spp * px)) <<'PY'
import json, sys
(aw, ac), (bw, bc) = (map(float, s.split()) for s in sys.argv[1:3])
m, label, load, n = json.loads(sys.argv[3]), sys.argv[4], sys.argv[5], int(sys.argv[6])
sa, sb, sm = n / aw, n / bw, m["sps"]
ca, cb, cm = n / ac, n / bc, m["sps_cpu"]
print(f"round {label} wall: A {sa/1e3:.0f}k B {sb/1e3:.0f}k M {sm/1e3:.0f}k sps (load {load}) "
      f"B/A {sb/sa:.3f} A/M {sa/sm:.3f} B/M {sb/sm:.3f} | per CPU-s: A {ca/1e3:.0f}k B {cb/1e3:.0f}k "
      f"M {cm/1e3:.0f}k B/A {cb/ca:.3f} A/M {ca/cm:.3f} B/M {cb/cm:.3f}")
PY
    done
done
