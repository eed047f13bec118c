# Shared by scripts/run and scripts/test: install what is missing, then configure and build.
# Sourced, not run.

PGVAR_ROOT=$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)
PGVAR_BUILD=${PGVAR_BUILD:-$PGVAR_ROOT/build}

# Debian packages the build and the tools need (python3-numpy and -scipy: the detector test;
# python3-jsonschema: the scripts' report check;
# ccache: every build, and scripts/bench-history's; Open MPI: `mpirun -n R pgvar sweep`).
PGVAR_PACKAGES=(cmake g++ make git libeigen3-dev libbox2d-dev libfmt-dev nlohmann-json3-dev
  libcli11-dev libexpected-dev librandom123-dev libboost-dev libgtest-dev libbenchmark-dev
  libbenchmark-tools python3-numpy python3-scipy python3-jsonschema ccache libopenmpi-dev
  openmpi-bin)

# The hardening builds (CMakePresets.json asan and tsan): clang with its sanitizer and libFuzzer
# runtimes, and LLVM's OpenMP runtime with its ThreadSanitizer tool (libarcher).
PGVAR_CLANG_PACKAGES=(clang libclang-rt-14-dev libomp-dev)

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

# Compiles go through ccache when it is installed. Paths under the repository are hashed relative
# to the build directory (CCACHE_BASEDIR), so that scripts/bench-regress's build of the base commit,
# a worktree laid out the same way under build-base/, hits on every file the commit left alone.
pgvar_ccache_flags() {
  command -v ccache >/dev/null && echo "-DCMAKE_CXX_COMPILER_LAUNCHER=ccache"
  return 0
}
export CCACHE_BASEDIR=${CCACHE_BASEDIR:-$PGVAR_ROOT} CCACHE_NOHASHDIR=${CCACHE_NOHASHDIR:-1}

# PGVAR_WERROR=ON (CI sets it): warnings in pgvar's own targets are errors. Off by default, so that
# a newer compiler's new warnings cannot break a user's build.
pgvar_werror_flag() { echo "-DPGVAR_WERROR=${PGVAR_WERROR:-OFF}"; }

# Arguments go to the build step (--target pgvar pgvar_bench).
pgvar_build() {
  # shellcheck disable=SC2046
  cmake -S "$PGVAR_ROOT" -B "$PGVAR_BUILD" -DCMAKE_BUILD_TYPE=Release $(pgvar_ccache_flags) \
    "$(pgvar_werror_flag)" >/dev/null
  cmake --build "$PGVAR_BUILD" -j "$(nproc)" "$@"
}

# Configure and build a preset of CMakePresets.json (asan, tsan) into its own directory.
pgvar_build_preset() {
  local preset=$1
  shift
  (cd "$PGVAR_ROOT" && cmake --preset "$preset" "$(pgvar_werror_flag)" >/dev/null &&
    cmake --build --preset "$preset" -j "$(nproc)" "$@")
}
