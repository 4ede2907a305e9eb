#!/usr/bin/env bash
# One task of a turboray render job array: the array task id selects the part or the frame.
#
#   sbatch --array=0-7   render.sbatch part  8  SCENE PARTS_DIR [RENDER OPTIONS...]
#   sbatch --array=0-199 render.sbatch frame 24 SCENE frames/shot_%04d.png [RENDER OPTIONS...]
#
# part:  task I renders part I/N of SCENE to PARTS_DIR/part-IIIII.exr (merge.sbatch merges them)
# frame: task K renders frame K at F frames per second to the output pattern
# TURBORAY names the binary (default: turboray on the PATH). Each task uses the CPUs Slurm
# gives it (SLURM_CPUS_PER_TASK; all of the node's without it). Outputs are written
# atomically: a killed or pre-empted task leaves no half-written file, and running it again
# (scontrol requeue, or sbatch --array=I) writes the same part.
#SBATCH --job-name=turboray-render
#SBATCH --requeue
set -euo pipefail
turboray=${TURBORAY:-turboray}
task=${SLURM_ARRAY_TASK_ID:?render.sbatch runs as a job array (sbatch --array=...)}
mode=${1:?usage: render.sbatch part N SCENE PARTS_DIR [OPTIONS] | frame FPS SCENE PATTERN [OPTIONS]}
count=$2 scene=$3 out=$4
shift 4
threads=(-t "${SLURM_CPUS_PER_TASK:-0}")
case "$mode" in
  part)
    mkdir -p "$out"
    exec "$turboray" "$scene" --part "$task/$count" -o "$out/part-$(printf %05d "$task").exr" --quiet "${threads[@]}" "$@"
    ;;
  frame)
    exec "$turboray" "$scene" --frame "$task" --fps "$count" -o "$out" --quiet "${threads[@]}" "$@"
    ;;
  *)
    echo "render.sbatch: unknown mode \"$mode\" (expected part or frame)" >&2
    exit 2
    ;;
esac
