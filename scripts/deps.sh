#!/usr/bin/env bash
# Installs what asphodel needs beyond the Rust toolchain: the HDF5 C library, fontconfig (the
# PNG plots' text, through plotters) and pkg-config (Debian's libhdf5-dev 1.10 works with the
# hdf5-metno bindings). As root it installs them with
# apt-get; otherwise it prints the one command to run and stops.
set -euo pipefail
if command -v pkg-config >/dev/null 2>&1 && pkg-config --exists hdf5 fontconfig 2>/dev/null; then
  exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "asphodel: installing libhdf5-dev libfontconfig1-dev pkg-config with apt-get" >&2
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libhdf5-dev libfontconfig1-dev fonts-dejavu-core pkg-config >/dev/null
  exit 0
fi
echo "asphodel needs HDF5 and fontconfig. Run:  sudo apt-get install -y libhdf5-dev libfontconfig1-dev fonts-dejavu-core pkg-config" >&2
exit 1
