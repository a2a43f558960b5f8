#!/usr/bin/env bash
# Installs what asphodel needs beyond the Rust toolchain: the HDF5 C library, fontconfig (the
# PNG plots' text, through plotters) and pkg-config (Debian's libhdf5-dev 1.10 works with the
# hdf5-metno bindings); and, for the `mpi` feature and its tests, OpenMPI with libclang (the
# bindings of the mpi crate are generated against the installed MPI). As root it installs them
# with apt-get; otherwise it prints the one command to run and stops.
set -euo pipefail
have_mpi() {
  command -v mpirun >/dev/null 2>&1 && pkg-config --exists ompi 2>/dev/null &&
    ls /usr/lib/llvm-*/lib/libclang.so* /usr/lib/x86_64-linux-gnu/libclang*.so* >/dev/null 2>&1
}
if command -v pkg-config >/dev/null 2>&1 && pkg-config --exists hdf5 fontconfig 2>/dev/null && have_mpi; then
  exit 0
fi
pkgs="libhdf5-dev libfontconfig1-dev fonts-dejavu-core pkg-config libopenmpi-dev openmpi-bin libclang-dev"
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "asphodel: installing $pkgs with apt-get" >&2
  apt-get update -qq
  # shellcheck disable=SC2086
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $pkgs >/dev/null
  exit 0
fi
echo "asphodel needs HDF5 and fontconfig (and OpenMPI with libclang for --features mpi). Run:  sudo apt-get install -y $pkgs" >&2
exit 1
