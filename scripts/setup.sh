# Shared by scripts/run and scripts/test: install what is missing, then configure and build.
# Sourced, not run.

PGVAR_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PGVAR_BUILD=${PGVAR_BUILD:-$PGVAR_ROOT/build}

# Debian packages the build and the tools need (python3-numpy and -scipy: the detector test;
# ccache: the builds of scripts/bench-history).
PGVAR_PACKAGES=(cmake g++ make git libeigen3-dev libbox2d-dev libfmt-dev nlohmann-json3-dev
  libcli11-dev librandom123-dev libboost-dev libgtest-dev libbenchmark-dev libbenchmark-tools
  python3-numpy python3-scipy ccache)

pgvar_install_missing() {
  local missing=() p
  for p in "${PGVAR_PACKAGES[@]}" "$@"; do
    dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
  done
  [ ${#missing[@]} -eq 0 ] && return 0
  echo "pgvar: installing ${missing[*]}" >&2
  local sudo=""
  [ "$(id -u)" -ne 0 ] && sudo="sudo"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
}

pgvar_build() {
  cmake -S "$PGVAR_ROOT" -B "$PGVAR_BUILD" -DCMAKE_BUILD_TYPE=Release "$@" >/dev/null
  cmake --build "$PGVAR_BUILD" -j "$(nproc)"
}
