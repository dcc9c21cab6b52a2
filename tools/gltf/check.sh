#!/usr/bin/env bash
# glTF export checks run by .ci/run: export the small statue test scene at four ages, and at
# young ages with the thin film as KHR_materials_iridescence, and run Khronos' glTF-Validator on
# both files (0 errors required). Needs node + npm; installs the
# pinned npm packages of package.json into tools/gltf/node_modules.
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT

(cd "$here" && npm install --no-audit --no-fund --silent)
(cd "$root" && cargo build -p patina-cli --bin patina)
"$target/debug/patina" export "$root/patina-cli/tests/data/statue_export.toml" \
    --years 0,5,20,100 -o "$out/statue.glb"
# A week and four months: the cuprite film is coherent at the first, gone at the second.
"$target/debug/patina" export "$root/patina-cli/tests/data/statue_export.toml" \
    --years 0.02,0.3 --thin-film iridescence -o "$out/statue_film.glb"
node "$here/validate.mjs" "$out/statue.glb" "$out/statue_film.glb"
