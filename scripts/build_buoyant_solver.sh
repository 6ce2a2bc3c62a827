#!/usr/bin/env bash
# Builds buoyantCellSimpleFoam (scripts/foam/buoyantCellSimpleFoam) against
# the installed OpenFOAM and prints the path of the executable on stdout
# (everything else goes to stderr).
#
# Why: OpenFOAM v1912's buoyant solvers correct the velocity through
# fvc::reconstruct of face fluxes and diverge on any moderately distorted
# mesh, even with gravity off (scripts/buoyant_limit.py). This solver solves
# the same Boussinesq equations from the same case files with the velocity
# corrected by cell gradients, as simpleFoam does, so that a body in a room
# (the occupant) can be run on this OpenFOAM.
#
# The Debian package ships the libraries but no headers and no wmake, so
# the headers come from the package's own source (`apt-get source openfoam`,
# the same version; as root this adds a deb-src entry beside the system's
# deb entries when there is none), linked into lnInclude directories as
# wmake would, and the solver is compiled with g++ and OpenFOAM's flags for
# this build (double precision, 32-bit labels). Everything lives under
# target/foam; a second run reuses it. Exits non-zero, with the reason on
# stderr, when OpenFOAM, its source or g++ cannot be had.
set -euo pipefail
cd "$(dirname "$0")/.."
say() { echo "build_buoyant_solver: $*" >&2; }
die() { say "$*"; exit 1; }
# No silent exit: a command that fails under `set -e` names itself.
trap 'say "failed (exit $?) at line $LINENO: $BASH_COMMAND"' ERR

# A deb-src entry for each of the system's deb entries (as root).
add_deb_src() {
  if [ -f /etc/apt/sources.list.d/debian.sources ]; then
    sed -E 's/^Types:.*/Types: deb-src/' /etc/apt/sources.list.d/debian.sources \
      > /etc/apt/sources.list.d/archmesh-deb-src.sources
  elif [ -f /etc/apt/sources.list ]; then
    sed -n 's/^deb /deb-src /p' /etc/apt/sources.list > /etc/apt/sources.list.d/archmesh-deb-src.list
  else
    die "no apt sources to add deb-src entries beside"
  fi
  say "added deb-src entries; apt-get update"
  apt-get update -qq >/dev/null
}

# Each library's headers and templates linked flat into its lnInclude, as
# wmake does (the first of two files of one name wins).
link_includes() {
  local d
  for d in OpenFOAM OSspecific/POSIX finiteVolume meshTools \
    TurbulenceModels/turbulenceModels TurbulenceModels/incompressible \
    transportModels/incompressible; do
    mkdir -p "$HEADERS/src/$d/lnInclude"
    find "$(pwd)/$HEADERS/src/$d" -path '*/lnInclude' -prune -o -type f \
      \( -name '*.H' -o -name '*.C' -o -name '*.h' \) -print0 |
      xargs -0 ln -s -t "$HEADERS/src/$d/lnInclude" 2>/dev/null || true
  done
}

SOLVER=buoyantCellSimpleFoam
SRC_DIR=scripts/foam/$SOLVER
WORK=target/foam
BIN=$WORK/bin/$SOLVER
mkdir -p "$WORK/bin"

newer_than_sources() {
  [ -x "$BIN" ] && [ -z "$(find "$SRC_DIR" -newer "$BIN" -type f)" ] && [ "$BIN" -nt "$0" ]
}
if newer_than_sources; then
  echo "$(pwd)/$BIN"
  exit 0
fi

command -v dpkg-query >/dev/null || die "dpkg-query missing: the solver is built against the openfoam Debian package"
VERSION=$(dpkg-query -W -f='${Version}' openfoam 2>/dev/null) || die "the openfoam Debian package is not installed (apt-get install openfoam)"
# grep reads the whole list: `grep -m1` would close the pipe early and,
# under pipefail, dpkg's SIGPIPE would fail the script one run in three.
FV_LIB=$(dpkg -L libopenfoam | grep '/libfiniteVolume.so$' || true)
[ -n "$FV_LIB" ] || die "libfiniteVolume.so not found in the libopenfoam package"
LIBS=$(dirname "${FV_LIB%%$'\n'*}")

if ! command -v g++ >/dev/null; then
  [ "$(id -u)" = 0 ] || die "g++ is missing and this is not root (apt-get install g++)"
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq g++ >/dev/null
fi

# The package's source: its src/ tree gives the headers.
HEADERS=$WORK/openfoam-src
if [ ! -f "$HEADERS/.linked" ]; then
  rm -rf "$HEADERS" && mkdir -p "$HEADERS"
  fetch() { (cd "$HEADERS" && apt-get source --download-only -qq openfoam >/dev/null 2>&1); }
  if ! fetch; then
    [ "$(id -u)" = 0 ] || die "apt-get source openfoam failed and this is not root (enable deb-src entries)"
    add_deb_src
    fetch || die "apt-get source openfoam failed even with deb-src entries"
  fi
  TARBALLS=("$HEADERS"/openfoam_*.orig.tar.*)
  TARBALL=${TARBALLS[0]}
  [ -f "$TARBALL" ] || die "apt-get source openfoam gave no source tarball"
  say "unpacking the headers of $(basename "$TARBALL") (package $VERSION)"
  tar -xf "$TARBALL" -C "$HEADERS" --strip-components=1 --wildcards \
    '*/src/OpenFOAM/*' '*/src/OSspecific/POSIX/*' '*/src/finiteVolume/*' \
    '*/src/meshTools/*' '*/src/TurbulenceModels/*' '*/src/transportModels/*'
  rm -f "$HEADERS"/openfoam_*
  link_includes
  touch "$HEADERS/.linked"
fi

S=$HEADERS/src
say "compiling $SOLVER"
g++ -std=c++11 -m64 -pthread -O2 -fPIC -ftemplate-depth-100 \
  -DOPENFOAM=1912 -DWM_DP -DWM_LABEL_SIZE=32 -DNoRepository \
  -I"$SRC_DIR" \
  -I"$S/finiteVolume/lnInclude" -I"$S/meshTools/lnInclude" \
  -I"$S/TurbulenceModels/turbulenceModels/lnInclude" \
  -I"$S/TurbulenceModels/incompressible/lnInclude" \
  -I"$S/transportModels" \
  -I"$S/transportModels/incompressible/singlePhaseTransportModel" \
  -I"$S/transportModels/incompressible/lnInclude" \
  -I"$S/OpenFOAM/lnInclude" -I"$S/OSspecific/POSIX/lnInclude" \
  "$SRC_DIR/$SOLVER.C" -o "$BIN.tmp" \
  -Xlinker --add-needed -Xlinker --no-as-needed -L"$LIBS" \
  -lfiniteVolume -lfvOptions -lmeshTools -lturbulenceModels \
  -lincompressibleTurbulenceModels -lincompressibleTransportModels \
  -lOpenFOAM -ldl -lm
mv "$BIN.tmp" "$BIN"
echo "$(pwd)/$BIN"
