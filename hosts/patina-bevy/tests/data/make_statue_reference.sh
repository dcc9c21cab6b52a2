#!/bin/sh
# Regenerates the reference data of tests/statue_matches_tracer.rs with the patina CLI (the
# reference tracer): for each age in statue_sun.toml's [aging] years (1, 5 and 20 years),
#   thickness_statue_<age>y.exr  the texture-space thickness maps (µm; channels cuprite,
#                                black_crust, brochantite; 256², float),
#   ref_<age>y.exr               the sun-only direct-light render of the statue at that age
#                                (linear RGB, 240 x 320, 64 spp),
# and mask.exr, 1 - the statue's coverage per pixel (statue_mask.toml).
#
# Usage: tests/data/make_statue_reference.sh   (PATINA=/path/to/patina to pick the binary;
# from the repository root, `cargo build --release -p patina-cli` builds one)
set -eu
here=$(cd "$(dirname "$0")" && pwd)
patina=${PATINA:-patina}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

"$patina" age "$here/statue_sun.toml" -o "$tmp/age"
for age in 1 5 20; do
    cp "$tmp/age/thickness_statue_${age}y.exr" "$here/thickness_statue_${age}y.exr"
    cp "$tmp/age/age_${age}.exr" "$here/ref_${age}y.exr"
done
"$patina" render "$here/statue_mask.toml" -o "$tmp/mask.exr"
cp "$tmp/mask.exr" "$here/mask.exr"
ls -l "$here"
