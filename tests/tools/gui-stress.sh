#!/usr/bin/env bash
# The GUI tests on a busy machine (issue 20, point 7): every GUI test (or those named) run N times
# in a row in each Blender, through ctest, while two other Blender processes bake in the background
# (headless, a long bake loop each on a generated scene, through the installed extension). Logs the
# load average before, during (sampled) and after each run, each test's result, and the pass/fail
# counts; the background bakes stop with the script (also on Ctrl+C or an error).
#
#   tests/tools/gui-stress.sh [-n N] [-b BUILD_DIR] [-l "5.2 4.3"] [-g "5.2 4.3"] [TEST...]
#
#   -n N        rounds (default 3)
#   -b DIR      the build tree (default: build next to this checkout), built and configured with the
#               Debian Blenders (cmake --preset default; the extension zip built)
#   -l LABELS   the Blenders whose GUI tests run (default "5.2 4.3")
#   -g LABELS   the Blenders of the two background bakes (default "5.2 4.3": one each)
#   TEST...     GUI test names (gui_test_live ...); default: every gui_test_*.py
#
# Log: BUILD_DIR/gui-stress/gui-stress-<time>.log (also printed), ctest's output of each round beside it.
# Exit status 0 when every run passed.
set -euo pipefail
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
source_dir=$(cd "$here/../.." && pwd)
rounds=3
build=$source_dir/build
labels="5.2 4.3"
loads="5.2 4.3"
while getopts "n:b:l:g:h" opt; do
    case $opt in
        n) rounds=$OPTARG ;;
        b) build=$(cd "$OPTARG" && pwd) ;;
        l) labels=$OPTARG ;;
        g) loads=$OPTARG ;;
        *) sed -n '2,18p' "$0"; exit 2 ;;
    esac
done
shift $((OPTIND - 1))
tests=("$@")
if [[ ${#tests[@]} -eq 0 ]]; then
    for f in "$source_dir"/tests/blender/gui_test_*.py; do tests+=("$(basename "$f" .py)"); done
fi
[[ -x $build/bin/blender-sid && -x $build/bin/blender-trixie ]] || {
    echo "gui-stress: $build has no Debian Blender launchers (configure it with cmake --preset default and build it)" >&2; exit 2; }
ls "$build"/dist/spacetime_sketch-*.zip >/dev/null 2>&1 || { echo "gui-stress: no extension zip in $build/dist: build first" >&2; exit 2; }

work=$build/gui-stress
mkdir -p "$work"
stamp=$(date -u +%Y%m%dT%H%M%SZ)
log=$work/gui-stress-$stamp.log
say() { printf '%s %s\n' "$(date -u +%H:%M:%S)" "$*" | tee -a "$log"; }
load() { cut -d' ' -f1-3 /proc/loadavg; }

# --- The background bakes ------------------------------------------------------------------------
cat >"$work/bake_loop.py" <<'EOF'
# A long bake loop (gui-stress.sh's background load): a 12-bone chain along a 600-sample wavy stroke
# with pen timing, baked over 600 frames again and again until killed.
import importlib
import sys
import time

import bpy
import numpy as np

ops = importlib.import_module("bl_ext.user_default.spacetime_sketch.operations")
bpy.ops.wm.read_homefile(use_empty=True)
scene = bpy.context.scene
scene.frame_start, scene.frame_end = 1, 600
gps = bpy.data.grease_pencils_v3 if bpy.app.version < (5, 0, 0) else bpy.data.grease_pencils
data = gps.new("Stroke")
gp = bpy.data.objects.new("Stroke", data)
scene.collection.objects.link(gp)
drawing = data.layers.new("Lines").frames.new(1).drawing
n = 600
y = np.linspace(-30.0, 30.0, n)
points = np.column_stack([np.zeros(n), y, 2.0 * np.sin(0.4 * y)]).astype(np.float32)
drawing.add_strokes([n])
drawing.attributes["position"].data.foreach_set("vector", points.ravel())
times = drawing.attributes.new("delta_time", 'FLOAT', 'POINT')
times.data.foreach_set("value", np.cumsum(np.full(n, 0.01) * (1.0 + 0.5 * np.sin(0.05 * np.arange(n)))).astype(np.float32))
cam = bpy.data.objects.new("Camera", bpy.data.cameras.new("Camera"))  # (looking at the plane x = 0 from +X)
cam.data.type, cam.data.ortho_scale = 'ORTHO', 70.0
cam.location, cam.rotation_euler = (80.0, 0.0, 0.0), (np.pi / 2, 0.0, np.pi / 2)
scene.collection.objects.link(cam)
scene.camera = cam
arm_data = bpy.data.armatures.new("Rig")
arm = bpy.data.objects.new("Rig", arm_data)
scene.collection.objects.link(arm)
bpy.context.view_layer.objects.active = arm
bpy.ops.object.mode_set(mode='EDIT')
previous = None
for i in range(12):
    bone = arm_data.edit_bones.new(f"b{i}")
    bone.head, bone.tail = (0.0, 0.5 * i, 0.0), (0.0, 0.5 * (i + 1), 0.0)
    if previous is not None:
        bone.parent, bone.use_connect = previous, True
    previous = bone
bpy.ops.object.mode_set(mode='OBJECT')
k = 0
while True:
    started = time.perf_counter()
    summary = ops.bake_new(bpy.context, "Stroke", "Rig", "b0", "b11", frames=(1, 600), replace_existing=True,
                           behavior="path")
    k += 1
    if k == 1 or k % 100 == 0:
        print(f"bake_loop: bake {k} in {time.perf_counter() - started:.2f} s: {summary.line()}", flush=True)
EOF

pids=()
stop_loads() {
    for pid in "${pids[@]}"; do
        kill -- "-$pid" 2>/dev/null || kill "$pid" 2>/dev/null || true
    done
    for pid in "${pids[@]}"; do wait "$pid" 2>/dev/null || true; done
    pids=()
}
trap 'stop_loads' EXIT
trap 'exit 130' INT TERM

launcher() { case $1 in 5.2) echo "$build/bin/blender-sid" ;; 4.3) echo "$build/bin/blender-trixie" ;; *) return 1 ;; esac; }

say "gui-stress: ${#tests[@]} GUI tests x $rounds rounds in Blender $labels; background bakes in Blender $loads"
say "load average before the background bakes: $(load)"
k=0
for label in $loads; do
    k=$((k + 1))
    installed=$build/blender-user/$label
    [[ -d $installed ]] || { say "no installed extension for $label in $installed: run one of its Blender tests first (the install fixture)"; exit 2; }
    user=$work/user-$k-$label  # (a copy: the tests' install fixture rewrites theirs while these run)
    rm -rf "$user"; cp -a "$installed" "$user"
    setsid env BLENDER_USER_RESOURCES="$user" "$(launcher "$label")" -b --python-exit-code 1 \
        -P "$work/bake_loop.py" >"$work/bake-loop-$k-$label.log" 2>&1 &
    pids+=($!)
    say "background bake $k: Blender $label (pid ${pids[-1]}, log $work/bake-loop-$k-$label.log)"
done
# (the loads under way: each Blender started and through its first bake, within 2 minutes)
for k in "${!pids[@]}"; do
    f=$(ls "$work"/bake-loop-$((k + 1))-*.log)
    for ((s = 0; s < 240; s++)); do
        grep -q 'bake_loop: bake 1 ' "$f" && break
        kill -0 "${pids[$k]}" 2>/dev/null || { say "background bake $((k + 1)) died: $(tail -3 "$f")"; exit 1; }
        sleep 0.5
    done
    grep -q 'bake_loop: bake 1 ' "$f" || { say "background bake $((k + 1)) did not start baking: see $f"; exit 1; }
done
say "load average with the background bakes: $(load)"

declare -A passed failed
regex=$(IFS='|'; echo "${tests[*]}")
total_pass=0
total_fail=0
for round in $(seq 1 "$rounds"); do
    for label in $labels; do
        samples=$work/loadavg-samples
        : >"$samples"
        ( while true; do load >>"$samples"; sleep 5; done ) &
        sampler=$!
        say "round $round, Blender $label: load before $(load)"
        out=$work/gui-stress-$stamp-round-$round-$label.log  # (ctest's output)
        set +e
        ctest --test-dir "$build" -R "^blender\\.${label//./\\.}\\.($regex)\$" --output-on-failure >"$out" 2>&1
        set -e
        kill "$sampler" 2>/dev/null; wait "$sampler" 2>/dev/null || true
        during=$(awk '{ if ($1 > max) max = $1; sum += $1; n++ } END { if (n) printf "mean %.2f, max %.2f (1-min, %d samples)", sum / n, max, n }' "$samples")
        say "round $round, Blender $label: load during $during; after $(load)"
        for name in "${tests[@]}"; do
            line=$(grep -E "Test +#[0-9]+: blender\\.${label//./\\.}\\.$name " "$out" | tail -1 || true)
            key="$label $name"
            if [[ $line == *" Passed "* ]]; then
                passed[$key]=$(( ${passed[$key]:-0} + 1 )); total_pass=$((total_pass + 1))
                say "  pass  $label $name ($(grep -oE '[0-9.]+ sec' <<<"$line"))"
            else
                failed[$key]=$(( ${failed[$key]:-0} + 1 )); total_fail=$((total_fail + 1))
                say "  FAIL  $label $name: ${line:-not run} (output: $out)"
            fi
        done
        for k in "${!pids[@]}"; do
            kill -0 "${pids[$k]}" 2>/dev/null || say "  (background bake $((k + 1)) is no longer running: see its log)"
        done
    done
done
stop_loads
say "load average after the background bakes stopped: $(load)"
say "counts (passed/runs):"
for label in $labels; do
    for name in "${tests[@]}"; do
        key="$label $name"
        say "  $label $name: ${passed[$key]:-0}/$(( ${passed[$key]:-0} + ${failed[$key]:-0} ))"
    done
done
for k in 1 2; do
    f=$(ls "$work"/bake-loop-$k-*.log 2>/dev/null | head -1)
    [[ -n $f ]] && say "background bake $k: $(grep 'bake_loop: bake' "$f" | tail -1 | cut -d: -f2 | sed 's/ in .*//') bakes done (at least)"
done
say "total: $total_pass passed, $total_fail failed; log $log"
[[ $total_fail -eq 0 ]]
