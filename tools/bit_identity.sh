#!/usr/bin/env bash
# Renders a fixed set of scenes with two bslc binaries and compares the images byte for byte.
#
# Usage: tools/bit_identity.sh BEFORE_BIN AFTER_BIN [OUT_DIR]
#
# Used to show that a refactoring changes no image: every case is rendered to PFM (raw float32
# pixels, no metadata such as render times) with the same seed by both binaries; the script then
# `cmp`s each pair and prints one line per case. It exits 1 if any pair differs or a render fails.
# A case renders with 2 threads, so the binaries are also checked against each other across the
# scheduling of tiles (the determinism tests check thread counts within one binary).
#
# The cases cover every integrator (vcm in its modes vcm and vm, and bslcvcm), every emitter type
# (infinite-emitter light subpaths included), the anisotropic and refraction culling lobes, the
# BSDF and texture plugins of the bundled scenes, and the sdg, Cornell box and veach-mis scenes
# named by issue #12. Each is small
# (a few seconds at most) so that the whole run takes about a minute on two cores.
set -u
if [ $# -lt 2 ]; then
    echo "usage: $0 BEFORE_BIN AFTER_BIN [OUT_DIR]" >&2
    exit 2
fi
before=$1
after=$2
out=${3:-/tmp/bslc-bit-identity}
root=$(cd "$(dirname "$0")/.." && pwd)
mkdir -p "$out/before" "$out/after"

# name | scene (relative to the repository root) | extra arguments
cases=(
    "sdg-path|scenes/sdg-mirror-caustic/scene.xml|--integrator path"
    "sdg-bdpt|scenes/sdg-mirror-caustic/scene.xml|--integrator bdpt"
    "sdg-lvcbpt|scenes/sdg-mirror-caustic/scene.xml|--integrator lvcbpt"
    "sdg-bslc|scenes/sdg-mirror-caustic/scene.xml|--integrator bslc"
    "sdg-bslc-f64|scenes/sdg-mirror-caustic/scene.xml|--integrator bslc --cull-rng f64"
    "sdg-bslc-cullonly|scenes/sdg-mirror-caustic/scene.xml|--integrator bslc --technique cull_only"
    "sdg-point-bslc|scenes/sdg-mirror-caustic/scene_pointlight.xml|--integrator bslc"
    "cbox-path|scenes/mitsuba3-cbox/cbox.xml|--integrator path"
    "cbox-bdpt|scenes/mitsuba3-cbox/cbox.xml|--integrator bdpt"
    "cbox-bslc|scenes/mitsuba3-cbox/cbox.xml|--integrator bslc"
    "bitterli-cbox-lvcbpt|scenes/bitterli-cornell-box/scene_v3.xml|--integrator lvcbpt"
    "cbox-caustic-bslc|scenes/mitsuba3-tutorials-cbox-caustic/cbox.xml|--integrator bslc"
    "veach-mis-path|scenes/mitsuba3-veach-mis/scene.xml|--integrator path"
    "veach-mis-bslc|scenes/mitsuba3-veach-mis/scene.xml|--integrator bslc"
    "bitterli-veach-mis-bdpt|scenes/bitterli-veach-mis/scene_v3.xml|--integrator bdpt"
    "area-path|scenes/test/bsdf_spheres/test_arealight_path.xml|--integrator path"
    "area-bdpt|scenes/test/bsdf_spheres/test_arealight_path.xml|--integrator bdpt"
    "constant-path|scenes/test/bsdf_spheres/test_constant_path.xml|--integrator path"
    "constant-lvcbpt|scenes/test/bsdf_spheres/test_constant_path.xml|--integrator lvcbpt"
    "envmap-path|scenes/test/bsdf_spheres/test_envmap_path.xml|--integrator path"
    "envmap-bdpt|scenes/test/bsdf_spheres/test_envmap_path.xml|--integrator bdpt"
    "point-path|scenes/test/bsdf_spheres/test_pointlight_path.xml|--integrator path"
    "point-bslc|scenes/test/bsdf_spheres/test_pointlight_path.xml|--integrator bslc"
    "spot-path|scenes/test/spot_light/test_spot_direct.xml|--integrator path"
    "spot-lvcbpt|scenes/test/spot_light/test_spot_direct.xml|--integrator lvcbpt"
    "directional-path|scenes/mitsuba3-data-tests/tests/scenes/floating_sphere/test_directional_direct.xml|--integrator path"
    "directional-bdpt|scenes/mitsuba3-data-tests/tests/scenes/floating_sphere/test_directional_direct.xml|--integrator bdpt"
    "textured-roughconductor-bdpt|scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_textured_roughconductor_path.xml|--integrator bdpt"
    "roughdielectric-path|scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughdielectric_path.xml|--integrator path"
    "roughplastic-path|scenes/mitsuba3-data-tests/tests/scenes/bsdf_spheres/test_roughplastic_nonlinear_path.xml|--integrator path"
    "matpreview-path|scenes/mitsuba3-matpreview/matpreview.xml|--integrator path"
    "matpreview-ao|scenes/mitsuba3-matpreview/matpreview.xml|--integrator ao"
    "cbox-normals|scenes/mitsuba3-cbox/cbox.xml|--integrator normals"
    "sdg-vcm|scenes/sdg-mirror-caustic/scene.xml|--integrator vcm --radius-factor 0.03"
    "sdg-bslcvcm|scenes/sdg-mirror-caustic/scene.xml|--integrator bslcvcm --radius-factor 0.03"
    "cbox-caustic-vm|scenes/mitsuba3-tutorials-cbox-caustic/cbox.xml|--integrator vcm --vcm-mode vm --radius-factor 0.03"
    "brushed-bslc|scenes/sdg-mirror-caustic/scene_brushed.xml|--integrator bslc"
    "frosted-bslc|scenes/test/frosted_pane/scene.xml|--integrator bslc"
    "sun-envmap-bslc|scenes/test/sun_mirror/scene.xml|--integrator bslc"
    "sun-directional-lvcbpt|scenes/test/sun_mirror/scene.xml|--integrator lvcbpt -D sky=directional -D ball=MetalBSDF"
)

status=0
same=0
for c in "${cases[@]}"; do
    IFS='|' read -r name scene extra <<<"$c"
    for side in before after; do
        if [ $side = before ]; then bin=$before; else bin=$after; fi
        # shellcheck disable=SC2086 # $extra holds several arguments
        if ! "$bin" render "$root/$scene" $extra --spp 4 --res 64x48 --seed 3 --threads 2 \
            --quiet -o "$out/$side/$name.pfm" >"$out/$side/$name.log" 2>&1; then
            echo "FAIL   $name ($side render failed: $out/$side/$name.log)"
            status=1
            continue 2
        fi
    done
    if cmp -s "$out/before/$name.pfm" "$out/after/$name.pfm"; then
        echo "same   $name"
        same=$((same + 1))
    else
        echo "DIFFER $name"
        status=1
    fi
done
echo "$same of ${#cases[@]} cases bit-identical"
exit $status
