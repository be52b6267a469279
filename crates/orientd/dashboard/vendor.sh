#!/bin/sh
# Refreshes the dashboard's third-party files in vendor/ from the npm registry
# (pinned versions below), with their licences. The output is checked in, so
# `cargo build` alone embeds a working dashboard; run this only to upgrade.
# The one edit: OrbitControls imports the bare specifier 'three', which a
# browser resolves only through an import map (an inline script, refused by
# the page's Content-Security-Policy), so it is pointed at the vendored file.
set -eu
THREE=0.187.0
UPLOT=1.6.32
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
npm pack --silent "three@$THREE" "uplot@$UPLOT" >/dev/null
mkdir three uplot
tar xzf "three-$THREE.tgz" -C three
tar xzf "uplot-$UPLOT.tgz" -C uplot
out="$here/vendor"
rm -rf "$out"
mkdir -p "$out"
cp three/package/build/three.core.js three/package/build/three.module.js "$out/"
sed "s#^} from 'three';#} from './three.module.js';#" \
    three/package/examples/jsm/controls/OrbitControls.js >"$out/OrbitControls.js"
grep -q "from './three.module.js';" "$out/OrbitControls.js"
cp three/package/LICENSE "$out/LICENSE.three"
cp uplot/package/dist/uPlot.esm.js uplot/package/dist/uPlot.min.css "$out/"
cp uplot/package/LICENSE "$out/LICENSE.uplot"
printf 'three %s (MIT), uplot %s (MIT), from the npm registry by vendor.sh\n' \
    "$THREE" "$UPLOT" >"$out/VERSIONS"
