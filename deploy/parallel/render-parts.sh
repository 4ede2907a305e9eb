#!/usr/bin/env bash
# Renders SCENE as N parts with GNU parallel on this machine (one single-threaded turboray
# per core, or JOBS at once), then merges them into IMAGE. Options after IMAGE go to every
# part's render. The parts go to IMAGE.parts/ and stay there: a failed or killed part can
# be rendered again alone, and the merge re-run.
#
#   deploy/parallel/render-parts.sh scenes/bunny.ray 8 bunny.png --width 800
#
# TURBORAY names the binary (default: turboray on the PATH).
set -euo pipefail
if [ $# -lt 3 ]; then
  echo "usage: render-parts.sh SCENE N IMAGE [RENDER OPTIONS...]" >&2
  exit 2
fi
turboray=${TURBORAY:-turboray}
scene=$1 count=$2 image=$3
shift 3
parts="$image.parts"
mkdir -p "$parts"
rm -f "$parts"/part-*.exr
# -q quotes every argument (paths with spaces); --halt stops at the first failed part.
seq 0 $((count - 1)) | parallel --will-cite --halt now,fail=1 -j "${JOBS:-100%}" -q \
  "$turboray" "$scene" --part "{}/$count" -o "$parts/part-{}.exr" --quiet -t 1 "$@"
"$turboray" merge "$parts"/part-*.exr -o "$image" --quiet
