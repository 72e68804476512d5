#!/usr/bin/env bash
# Validate the glTF that dfn writes with the Khronos glTF validator (0 errors required):
#   - the bundled assets/mannequin.glb, which must also be byte-identical to what
#     `dfn mannequin` writes now (regenerate: cargo run -p dfn-cli -- mannequin --out assets/mannequin.glb);
#   - an animation exported onto the mannequin, an IK-feet rig facing -Z with a prop skin and,
#     when the shared test rigs are present, onto CesiumMan, Mesh2Motion's human and KayKit's
#     Knight; the Fox (a quadruped) must be refused with the missing bones listed.
# Installs the validator (npm package gltf-validator, pinned) into $DFN_TOOLS_DIR
# (default: target/tools). Set DFN_BLENDER_CHECK=1 to also import the outputs in Blender.
# Exits non-zero on any validation error or failed check.
set -euo pipefail

ROOT=$(cd "$(dirname "$0")/.." && pwd)
TOOLS=${DFN_TOOLS_DIR:-$ROOT/target/tools}
ASSETS=${DFN_ASSETS_DIR:-$ROOT/../shared/assets}
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
VALIDATOR_VERSION=2.0.0-dev.3.10
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
fail=0

# 1. The validator and a small driver that prints each report's counts.
VDIR=$TOOLS/gltf-validator
if [ ! -f "$VDIR/node_modules/gltf-validator/package.json" ] ||
    ! grep -q "\"version\": \"$VALIDATOR_VERSION\"" "$VDIR/node_modules/gltf-validator/package.json"; then
    command -v npm >/dev/null || { echo "check-gltf: npm is required (apt-get install npm)" >&2; exit 1; }
    mkdir -p "$VDIR"
    (cd "$VDIR" && npm install --silent --no-audit --no-fund --no-save "gltf-validator@$VALIDATOR_VERSION" >/dev/null)
fi
cat > "$VDIR/validate.js" <<'JS'
const fs = require('fs');
const path = require('path');
const validator = require('gltf-validator');
(async () => {
  let errors = 0;
  for (const f of process.argv.slice(2)) {
    const report = await validator.validateBytes(new Uint8Array(fs.readFileSync(f)), {
      uri: path.basename(f),
      externalResourceFunction: (uri) => new Promise((ok, fail) =>
        fs.readFile(path.join(path.dirname(f), decodeURIComponent(uri)),
          (e, d) => (e ? fail(e.toString()) : ok(new Uint8Array(d))))),
    });
    const i = report.issues;
    console.log(`${path.basename(f)}: ${i.numErrors} errors, ${i.numWarnings} warnings, ` +
      `${i.numInfos} infos, ${i.numHints} hints (gltf-validator ${validator.version()})`);
    for (const m of i.messages.filter((m) => m.severity <= 1).slice(0, 30)) {
      console.log(`  [${m.severity === 0 ? 'error' : 'warning'}] ${m.code} ${m.pointer || ''}: ${m.message}`);
    }
    errors += i.numErrors;
  }
  console.log(`validator errors: ${errors}`);
  process.exit(errors ? 1 : 0);
})().catch((e) => { console.error(e); process.exit(2); });
JS

# 2. The CLI.
# The whole workspace's feature set (as `cargo test --workspace --release`): `-p dfn-cli` alone
# unifies features differently and would rebuild burn.
(cd "$ROOT" && cargo build --quiet --release --workspace --all-targets)
DFN=$TARGET/release/dfn

"$DFN" fixture --out "$OUT/fixture.dfn" >/dev/null
"$DFN" mannequin --out "$OUT/mannequin.glb"
if ! cmp -s "$OUT/mannequin.glb" "$ROOT/assets/mannequin.glb"; then
    echo "check-gltf: assets/mannequin.glb is stale; regenerate it with:" >&2
    echo "  cargo run -p dfn-cli -- mannequin --out assets/mannequin.glb" >&2
    fail=1
fi
files=("$ROOT/assets/mannequin.glb")
"$DFN" generate --model "$OUT/fixture.dfn" --seconds 3 --rig "$ROOT/assets/mannequin.glb" \
    --out "$OUT/mannequin_dfn.glb" --filmstrip "$OUT/mannequin_dfn.png" | grep -v '^  '
files+=("$OUT/mannequin_dfn.glb")
"$DFN" generate --model "$OUT/fixture.dfn" --seconds 3 --out "$OUT/canonical.bvh" >/dev/null
# A test rig variant: Unreal names, A-pose, extra spine and twist joints, a ground root joint,
# under a Z-up centimetre armature.
"$DFN" mannequin --names unreal --arm-down 45 --extra-spine 2 --twist --root-joint --z-up-cm \
    --scale 1.15 --out "$OUT/unreal_apose.glb" >/dev/null
"$DFN" generate --model "$OUT/fixture.dfn" --seconds 3 --rig "$OUT/unreal_apose.glb" \
    --out "$OUT/unreal_apose_dfn.glb" | grep -v '^  '
files+=("$OUT/unreal_apose.glb" "$OUT/unreal_apose_dfn.glb")
# Conventions: feet as IK targets under a root, facing -Z (VRM 0.x), a prop skin listed first.
"$DFN" mannequin --names rigify --ik-feet --facing-back --prop-skin --out "$OUT/ik_feet.glb" >/dev/null
"$DFN" generate --model "$OUT/fixture.dfn" --seconds 3 --rig "$OUT/ik_feet.glb" \
    --out "$OUT/ik_feet_dfn.glb" | grep -v '^  '
files+=("$OUT/ik_feet.glb" "$OUT/ik_feet_dfn.glb")

CESIUM=$ASSETS/gltf/CesiumMan/CesiumMan.glb
FOX=$ASSETS/gltf/Fox/Fox.glb
if [ -f "$CESIUM" ]; then
    "$DFN" generate --model "$OUT/fixture.dfn" --seconds 3 --rig "$CESIUM" \
        --out "$OUT/cesium_man_dfn.glb" | grep -v '^  '
    files+=("$OUT/cesium_man_dfn.glb")
else
    echo "check-gltf: SKIPPED CesiumMan (not found at $CESIUM; set DFN_ASSETS_DIR)"
fi
# Shared rigs of other conventions (thighs above the pelvis; KayKit's Palm hands, pelvis under
# Body and IK-target feet under a x100 armature).
for rig in Mesh2MotionHumanMale/human-male KayKitKnight/Knight; do
    if [ -f "$ASSETS/gltf/$rig.glb" ]; then
        name=$(basename "$rig")
        "$DFN" generate --model "$OUT/fixture.dfn" --seconds 3 --rig "$ASSETS/gltf/$rig.glb" \
            --out "$OUT/${name}_dfn.glb" | grep -v '^  '
        files+=("$OUT/${name}_dfn.glb")
    else
        echo "check-gltf: SKIPPED $rig (not found under $ASSETS/gltf)"
    fi
done
if [ -f "$FOX" ]; then
    if "$DFN" generate --model "$OUT/fixture.dfn" --seconds 1 --rig "$FOX" --out "$OUT/fox.glb" \
        >"$OUT/fox.log" 2>&1; then
        echo "check-gltf: the Fox (a quadruped) was not refused" >&2
        fail=1
    elif ! grep -q "missing required humanoid bones" "$OUT/fox.log"; then
        echo "check-gltf: the Fox was refused without listing missing bones:" >&2
        cat "$OUT/fox.log" >&2
        fail=1
    else
        echo "Fox refused as expected: $(grep -o 'missing required humanoid bones[^.]*' "$OUT/fox.log")"
    fi
fi

# 3. Validate.
node "$VDIR/validate.js" "${files[@]}" || fail=1

# 4. Optionally, Blender.
if [ "${DFN_BLENDER_CHECK:-0}" = 1 ]; then
    if command -v blender >/dev/null; then
        blender -b --python "$ROOT/scripts/blender_check.py" -- \
            "$OUT/canonical.bvh" 90 "$OUT/mannequin_dfn.glb" 90 \
            $([ -f "$OUT/cesium_man_dfn.glb" ] && echo "$OUT/cesium_man_dfn.glb 90") 2>&1 |
            grep -E '^/|SKIPPED' || fail=1
    else
        echo "check-gltf: SKIPPED Blender (not installed)"
    fi
fi

if [ "$fail" != 0 ]; then
    echo "check-gltf: FAILED" >&2
    exit 1
fi
echo "check-gltf: OK"
