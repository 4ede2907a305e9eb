#!/usr/bin/env bash
# Merges the parts of a turboray render job array into the image; submit it to run after
# the array succeeded:
#
#   jobid=$(sbatch --parsable --array=0-7 render.sbatch part 8 SCENE PARTS_DIR)
#   sbatch --dependency=afterok:$jobid --kill-on-invalid-dep=yes merge.sbatch PARTS_DIR IMAGE
#
# The merge refuses missing, duplicated and mismatched parts (the message is in the job's
# output); it can be re-run at any time. TURBORAY names the binary (default: turboray).
#SBATCH --job-name=turboray-merge
set -euo pipefail
turboray=${TURBORAY:-turboray}
parts=${1:?usage: merge.sbatch PARTS_DIR IMAGE}
image=${2:?usage: merge.sbatch PARTS_DIR IMAGE}
shopt -s nullglob
files=("$parts"/part-*.exr)
if [ "${#files[@]}" -eq 0 ]; then
  echo "merge.sbatch: no parts (part-*.exr) in $parts" >&2
  exit 1
fi
exec "$turboray" merge "${files[@]}" -o "$image"
