#!/usr/bin/env bash
# Rebuilds three-bvh.min.js (three.js core + BVHLoader + entry.js, minified, one IIFE named
# StyleGesturesViewer) from the npm packages pinned in package.json. The bundle is committed,
# so neither building nor testing the project needs npm; run this only to change entry.js or
# the three.js version, then commit the bundle and THREE-LICENSE.
set -euo pipefail
cd "$(dirname "$0")"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp package.json entry.js "$work/"
(cd "$work" && npm install --no-audit --no-fund --silent >/dev/null)
"$work/node_modules/.bin/esbuild" "$work/entry.js" --bundle --minify --format=iife \
    --global-name=StyleGesturesViewer --target=es2020 --legal-comments=none \
    --outfile=three-bvh.min.js.tmp
mv three-bvh.min.js.tmp three-bvh.min.js
cp "$work/node_modules/three/LICENSE" THREE-LICENSE
echo "three-bvh.min.js: $(wc -c < three-bvh.min.js) bytes (three $(node -p "require('$work/node_modules/three/package.json').version"))"
