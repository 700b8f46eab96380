#!/bin/sh
# Regenerates sample_data/photos/ (12 synthetic views of the sample model at
# a fixed random alpha, with truth.json, truth.obj and intrinsics.json)
# bit-identically. Run from anywhere after building:
#   cmake --build build --target headfit && scripts/make_sample_photos.sh
# HEADFIT=path/to/headfit overrides the binary; an argument writes elsewhere
# (the slow test regenerates into a temporary folder and compares).
set -eu
cd "$(dirname "$0")/.."
HEADFIT=${HEADFIT:-build/headfit}
OUT=${1:-sample_data/photos}
if [ ! -x "$HEADFIT" ]; then
  echo "make_sample_photos.sh: $HEADFIT not found; build it or set HEADFIT=" >&2
  exit 1
fi
"$HEADFIT" synth --model sample_data/model -o "$OUT" \
  --random 1 --views 12 --rig ring --size 1024x768 --focal-mm 50 \
  --noise 1 --seed 0 --texture-seed 7 --annotations
