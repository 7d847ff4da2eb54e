#!/bin/sh
# Regenerates vendor/ from the lockfile: the page loads d3 from the server, never from a CDN.
# Run after changing the d3 version in package.json (npm install, then this); commit vendor/.
set -eu
cd "$(dirname "$0")"
npm ci --no-audit --no-fund --silent
mkdir -p vendor
cp node_modules/d3/dist/d3.min.js vendor/d3.min.js
cp node_modules/d3/LICENSE vendor/d3.LICENSE
version=$(node -p 'require("./node_modules/d3/package.json").version')
printf 'd3 %s (npm, package-lock.json), dist/d3.min.js\n' "$version" > vendor/VERSIONS
echo "vendored d3 $version into web/vendor/"
