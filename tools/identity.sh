#!/usr/bin/env bash
# Renders a fixed set — every integrator and its main options on the diffuse and glossy
# Cornell boxes and the interior, small and fast — and prints a digest of every channel of
# each image (tools' exr_digest; header attributes such as the time are left out).
# Run it before and after a refactor and diff the two listings:
#   tools/identity.sh /tmp/before > before.txt   # … change …
#   tools/identity.sh /tmp/after  > after.txt && diff before.txt after.txt
# With BASE=/tmp/before set, each line also gives the relMSE against the same image there.
# BIN overrides the binary (default target/release/manylights).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: tools/identity.sh OUTDIR}
mkdir -p "$out"
bin=${BIN:-target/release/manylights}
[ -n "${BIN:-}" ] || cargo build --release --quiet --bin manylights
cargo build --release --quiet --example exr_digest
digest=target/release/examples/exr_digest
scenes=(cbox:scenes/cbox/cbox.xml glossy:scenes/cbox/cbox-glossy.xml interior:scenes/interior/interior.xml)
runs=(
  "path|--integrator path --spp 8"
  "direct|--integrator direct --spp 8"
  "ir|--integrator ir --vpls 2000 --spp 2"
  "ir-passes|--integrator ir --vpls 1000 --passes 2 --spp 2"
  "ir-comp|--integrator ir --vpls 2000 --spp 2 --compensate"
  "ir-emitters|--integrator ir --vpls 2000 --spp 2 --direct emitters"
  "ir-vsl|--integrator ir --vpls 1000 --spp 2 --vsl"
  "ir-rej|--integrator ir --vpls 2000 --spp 2 --vpl-rejection"
  "ir-clampoff|--integrator ir --vpls 2000 --spp 2 --clamp off"
  "lightcuts|--integrator lightcuts --vpls 20000 --spp 2"
  "lightcuts-rec|--integrator lightcuts --vpls 20000 --spp 2 --reconstruct"
  "lightcuts-emit|--integrator lightcuts --vpls 20000 --spp 2 --direct emitters"
  "slc|--integrator slc --vpls 20000 --spp 2"
  "mdlc|--integrator mdlc --vpls 20000 --spp 8 --error 0.3"
  "mdlc-comp|--integrator mdlc --vpls 20000 --spp 8 --error 0.3 --compensate"
  "mrcs|--integrator mrcs --vpls 5000 --rows 64 --columns 200 --spp 2"
  "lightslice|--integrator lightslice --vpls 5000 --rows 64 --columns 200 --spp 2"
  "visclust|--integrator visclust --vpls 5000 --rows 64 --columns 200 --spp 2"
  "kmeans|--integrator kmeans-vis --vpls 5000 --columns 100 --spp 2"
)
for s in "${scenes[@]}"; do
  name=${s%%:*}; file=${s#*:}
  for r in "${runs[@]}"; do
    tag=${r%%|*}; opts=${r#*|}
    img="$out/$name-$tag.exr"
    # shellcheck disable=SC2086
    "$bin" render "$file" --res 64x48 --seed 7 --sampler sobol -q $opts -o "$img"
    if [ -n "${BASE:-}" ] && [ -f "$BASE/$name-$tag.exr" ]; then
      line=$("$digest" "$BASE/$name-$tag.exr" "$img" | tail -1)
    else
      line=$("$digest" "$img")
    fi
    echo "$name-$tag ${line%%  *} ${line##*]}"
  done
done
