#!/usr/bin/env bash
# fathom's main job on the built-in default scene: installs what is missing, builds Release,
# generates the full-body CT phantom, and renders it with the autopsy presets.
set -euo pipefail
cd "$(dirname "$0")"
.ci/install-deps.sh

cmake -S . -B build/release -G Ninja -DCMAKE_BUILD_TYPE=Release >/dev/null
cmake --build build/release --target fathom
fathom=build/release/cli/fathom

mkdir -p out
phantom=out/body.nrrd
dims=${FATHOM_DEMO_DIMS:-256,256,640}
spacing=${FATHOM_DEMO_SPACING:-1.8,1.8,3.0}
stamp="$dims $spacing"
if [[ ! -f $phantom || "$(cat out/.body-spec 2>/dev/null)" != "$stamp" ]]; then
  "$fathom" phantom --dims "$dims" --spacing "$spacing" --seed 1 -o "$phantom"
  echo "$stamp" > out/.body-spec
  rm -f out/body.fvb
fi
# Packed once; the renderer reads blocks from the .fvb (a plain volume would be packed into a
# temporary .fvb on every render).
[[ -f out/body.fvb ]] || "$fathom" pack "$phantom" -o out/body.fvb

size=${FATHOM_DEMO_SIZE:-1024x1024}
written=()
for tf in bodybag skin bone; do
  for view in front:0 side:90; do
    name=${view%%:*}; az=${view##*:}
    img="out/phantom-$tf-$name.png"
    "$fathom" render out/body.fvb --tf "$tf" --azimuth "$az" --size "$size" --shade \
      --stats "out/phantom-$tf-$name.json" -o "$img"
    written+=("$img")
  done
done

# The same view from a pool of 1/30 of the voxel bytes, blocks at TF-chosen levels.
budget=$(( $(echo "$dims" | tr ',' '*') * 2 / 30 ))
img=out/phantom-bone-front-30to1.png
"$fathom" render out/body.fvb --tf bone --size "$size" --shade --budget "$budget" \
  --stats out/phantom-bone-front-30to1.json -o "$img"
written+=("$img")

data=../shared/data/lidc_chest_ct_dicom
if [[ -d $data ]]; then
  for tf in bone skin; do
    img="out/lidc-chest-$tf-front.png"
    "$fathom" render "$data" --tf "$tf" --size "$size" --shade \
      --stats "out/lidc-chest-$tf-front.json" -o "$img"
    written+=("$img")
  done
else
  echo "note: $data not found; skipping the real CT rendering" >&2
fi

echo "images:"
for f in "${written[@]}"; do echo "  $(pwd)/$f"; done
