#!/usr/bin/env bash
# Installs the Debian packages regimemap needs, only those missing. Idempotent; silent when
# everything is present. Usage: scripts/install-deps.sh [--test]  (--test adds test-only tools)
set -euo pipefail
pkgs=(build-essential cmake pkg-config git
      libboost1.81-dev libboost-program-options1.81-dev
      nlohmann-json3-dev libsqlite3-dev sqlite3 libeigen3-dev libhdf5-dev hdf5-tools
      libgtest-dev libbenchmark-dev libcli11-dev libssl-dev)
if [[ "${1:-}" == "--test" ]]; then
  pkgs+=(python3 python3-h5py python3-numpy chromium lammps slurm-wlm munge)
  # the libFuzzer targets' build check (CTest fuzz_targets_build, scripts/fuzz.sh)
  pkgs+=(clang libfuzzer-14-dev libomp-dev)
  # node/npm may come from another source (e.g. NodeSource); only ask Debian when absent
  command -v npm >/dev/null 2>&1 || pkgs+=(nodejs npm)
fi
missing=()
for p in "${pkgs[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if ((${#missing[@]})); then
  echo "installing: ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  SUDO=""; [[ $(id -u) -ne 0 ]] && SUDO="sudo"
  $SUDO apt-get update -qq >/dev/null
  $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
fi
# The browser test's driver (playwright-core, pinned in tests/web/package-lock.json); it uses
# Debian's chromium above, so npm downloads no browser.
if [[ "${1:-}" == "--test" && ! -d "$(dirname "$0")/../tests/web/node_modules/playwright-core" ]]; then
  echo "installing: tests/web node modules (npm ci)" >&2
  (cd "$(dirname "$0")/../tests/web" && npm ci --no-audit --no-fund --silent)
fi
