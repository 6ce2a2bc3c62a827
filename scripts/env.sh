# Sourced by scripts/test and scripts/nightly (from the repository root):
# installs the openfoam Debian package (apt-get, as root, when missing) and
# loads its environment, installs scripts/requirements.txt into .venv, and
# sets PY and skip_or_fail. With CI set (or ARCHMESH_REQUIRE_TOOLS=1) a
# missing tool is a failure instead of a skip.
ROOT=$(pwd)
if [ -n "${CI:-}" ]; then export ARCHMESH_REQUIRE_TOOLS=1; fi
REQUIRE=${ARCHMESH_REQUIRE_TOOLS:-0}

skip_or_fail() {
  if [ "$REQUIRE" = 1 ]; then echo "FAILED: $1" >&2; exit 1; fi
  echo "SKIPPED: $1"
}

echo "== installing OpenFOAM (Debian package openfoam) if missing"
FOAM_RC=/usr/share/openfoam/etc/bashrc
if [ ! -f "$FOAM_RC" ]; then
  if [ "$(id -u)" = 0 ]; then
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq openfoam >/dev/null
  else
    skip_or_fail "openfoam is not installed and this is not root (apt-get install openfoam)"
  fi
fi
if [ -f "$FOAM_RC" ]; then
  # OpenFOAM's bashrc is not written for `set -eu`.
  set +eu
  # shellcheck disable=SC1090
  source "$FOAM_RC" >/dev/null 2>&1
  set -eu
fi

# shellcheck source=scripts/venv.sh
source scripts/venv.sh
