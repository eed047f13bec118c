cmake_minimum_required(VERSION 3.25)
project(pgvar VERSION 0.1.0 LANGUAGES CXX)

option(PGVAR_BUILD_TESTS "Build the unit tests" ON)
option(PGVAR_BUILD_BENCH "Build pgvar_bench" ON)
option(PGVAR_NATIVE "Optimise for this machine's CPU (-march=native)" ON)
# CI builds with warnings as errors; a user's newer compiler may warn about more, and must not
# break their build, so it is off by default.
option(PGVAR_WERROR "Treat compiler warnings in pgvar's own targets as errors" OFF)
# Hardening builds (CMakePresets.json: asan, tsan). PGVAR_SANITIZE is passed to -fsanitize= for
# every target, e.g. "address,undefined" or "thread". PGVAR_FUZZ adds the libFuzzer targets
# (src/fuzz/), which need clang.
set(PGVAR_SANITIZE "" CACHE STRING "Sanitizers for every target (-fsanitize=...), empty for none")
option(PGVAR_FUZZ "Build the libFuzzer targets in src/fuzz (clang only)" OFF)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

if(PGVAR_SANITIZE)
  add_compile_options(-fsanitize=${PGVAR_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${PGVAR_SANITIZE})
endif()
if(PGVAR_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "PGVAR_FUZZ needs clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++")
  endif()
  # Coverage feedback for the fuzzer from everything the targets call; libFuzzer's main is
  # linked into the fuzz targets only.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(box2d REQUIRED)
find_package(fmt REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenMP REQUIRED)
find_package(CLI11 REQUIRED)
find_package(tl-expected REQUIRED)  # header-only: Result<T> (model/result.h)
find_package(Boost 1.74 REQUIRED)  # header-only: Boost.Random's ziggurat normal
find_path(RANDOM123_INCLUDE_DIR Random123/philox.h REQUIRED)

# Build facts the report records in its meta section.
execute_process(COMMAND git rev-parse --short=12 HEAD WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                OUTPUT_VARIABLE PGVAR_GIT_COMMIT OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
if(NOT PGVAR_GIT_COMMIT)
  set(PGVAR_GIT_COMMIT "unknown")
endif()
string(TOUPPER "${CMAKE_BUILD_TYPE}" _pgvar_bt)

# The core library: everything in src/ and envs/ but the tests, the benchmarks, the command-line
# front end (src/cli/main.cpp and its commands), the MPI executor (linked into pgvar only) and the
# fuzz targets.
file(GLOB_RECURSE PGVAR_CORE_SOURCES CONFIGURE_DEPENDS src/*.cpp envs/*.cpp)
list(FILTER PGVAR_CORE_SOURCES EXCLUDE REGEX "_test\\.cpp$|_bench\\.cpp$|/cli/main\\.cpp$|/cli/commands/|/sweep/mpi/|/fuzz/")
add_library(pgvar_core STATIC ${PGVAR_CORE_SOURCES})
add_library(pgvar::core ALIAS pgvar_core)
# The report schema (src/report/report_schema.json) compiled in: one description for the writer and the
# readers, with no file to find at run time. Re-configured when the .json changes.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS src/report/report_schema.json)
file(READ ${CMAKE_SOURCE_DIR}/src/report/report_schema.json PGVAR_REPORT_SCHEMA_TEXT)
configure_file(src/report/report_schema_text.h.in ${CMAKE_BINARY_DIR}/generated/report_schema_text.h @ONLY)
# The default study (src/config/default_sweep.json), compiled in the same way.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS src/config/default_sweep.json)
file(READ ${CMAKE_SOURCE_DIR}/src/config/default_sweep.json PGVAR_DEFAULT_SWEEP_TEXT)
configure_file(src/config/default_sweep_text.h.in ${CMAKE_BINARY_DIR}/generated/default_sweep_text.h @ONLY)
# Includes name their layer from the root: "core/rollout.h" (src/), "envs/chain/chain.h" (the
# repository root).
target_include_directories(pgvar_core PUBLIC src ${CMAKE_SOURCE_DIR} ${RANDOM123_INCLUDE_DIR}
                           ${CMAKE_BINARY_DIR}/generated)
target_link_libraries(pgvar_core PUBLIC Eigen3::Eigen Boost::headers box2d::box2d fmt::fmt
                      nlohmann_json::nlohmann_json OpenMP::OpenMP_CXX tl::expected)
target_compile_options(pgvar_core PUBLIC -Wall -Wextra $<$<BOOL:${PGVAR_WERROR}>:-Werror>)
# No contraction of a * b + c into one fused multiply-add: with it the compiler decides, per
# inlining context, which products round, and the same config gave other last bits after an
# unrelated file was recompiled. Without it every expression rounds as it is written, in every
# build and at every call site.
target_compile_options(pgvar_core PUBLIC -ffp-contract=off)
# GCC 12's intrinsics headers warn about their own code once inlined (src/core/intrinsics_prelude.h).
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(pgvar_core PUBLIC -include ${CMAKE_SOURCE_DIR}/src/core/intrinsics_prelude.h)
endif()
if(PGVAR_NATIVE)
  target_compile_options(pgvar_core PUBLIC -march=native)
endif()
# Only the two files that write build facts into reports see them: a new commit then recompiles
# those two, not the whole core (and ccache keeps the rest across commits).
set_source_files_properties(src/sweep/run_meta.cpp src/cli/fdcheck.cpp PROPERTIES COMPILE_DEFINITIONS
  "PGVAR_VERSION=\"${PROJECT_VERSION}\";PGVAR_GIT_COMMIT=\"${PGVAR_GIT_COMMIT}\"")
target_compile_definitions(pgvar_core PRIVATE
  PGVAR_COMPILER="${CMAKE_CXX_COMPILER_ID} ${CMAKE_CXX_COMPILER_VERSION}"
  PGVAR_FLAGS="${CMAKE_CXX_FLAGS} ${CMAKE_CXX_FLAGS_${_pgvar_bt}} -ffp-contract=off$<$<BOOL:${PGVAR_NATIVE}>: -march=native>")

file(GLOB PGVAR_COMMAND_SOURCES CONFIGURE_DEPENDS src/cli/commands/*.cpp)
add_executable(pgvar src/cli/main.cpp ${PGVAR_COMMAND_SOURCES})
target_link_libraries(pgvar PRIVATE pgvar::core CLI11::CLI11)

# MPI (Debian libopenmpi-dev): `mpirun -n R pgvar sweep` spreads the groups over ranks. On when
# Open MPI is found; without it pgvar and every other test build and run the same.
option(PGVAR_MPI "Build pgvar with MPI when an MPI library is found" ON)
set(PGVAR_HAVE_MPI OFF)
if(PGVAR_MPI)
  set(MPI_CXX_SKIP_MPICXX ON)  # the C API only: no libmpi_cxx
  find_package(MPI COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    set(PGVAR_HAVE_MPI ON)
    target_sources(pgvar PRIVATE src/sweep/mpi/mpi_executor.cpp)
    target_link_libraries(pgvar PRIVATE MPI::MPI_CXX)
    target_compile_definitions(pgvar PRIVATE PGVAR_HAVE_MPI=1)
  else()
    message(STATUS "pgvar: no MPI found (apt-get install libopenmpi-dev): built without mpirun support")
  endif()
endif()

if(PGVAR_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
  include(GoogleTest)
  # Seconds per test; the statistical audits run several times slower under a sanitizer.
  if(PGVAR_SANITIZE)
    set(PGVAR_TEST_TIMEOUT 1800)
  else()
    set(PGVAR_TEST_TIMEOUT 600)
  endif()
  # One test binary per *_test.cpp, named after the file.
  function(pgvar_add_test source)
    get_filename_component(name ${source} NAME_WE)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE pgvar::core GTest::gtest_main)
    target_compile_definitions(${name} PRIVATE PGVAR_BINARY="$<TARGET_FILE:pgvar>"
                               PGVAR_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
    add_dependencies(${name} pgvar)
    gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT ${PGVAR_TEST_TIMEOUT})
  endfunction()
  file(GLOB_RECURSE PGVAR_TEST_SOURCES CONFIGURE_DEPENDS src/*_test.cpp envs/*_test.cpp)
  list(FILTER PGVAR_TEST_SOURCES EXCLUDE REGEX "/sweep/mpi/")
  foreach(source ${PGVAR_TEST_SOURCES})
    pgvar_add_test(${source})
  endforeach()
  if(PGVAR_HAVE_MPI)
    pgvar_add_test(src/sweep/mpi/mpi_sweep_test.cpp)
  endif()
  # The committed reference study: its tables, findings and README blocks regenerate identically.
  add_test(NAME docs_match_committed_report
           COMMAND bash ${CMAKE_SOURCE_DIR}/scripts/check-docs $<TARGET_FILE:pgvar>)
  # The configs the README and the notes show run as pasted (comments included).
  add_test(NAME readme_examples_run
           COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/readme_examples_test.py $<TARGET_FILE:pgvar>)
  set_tests_properties(readme_examples_run PROPERTIES TIMEOUT 300)
  # The bench tooling's Python tests (Debian's python3, with numpy and scipy): NAME runs SCRIPT,
  # killed after TIMEOUT seconds.
  function(pgvar_add_python_test name script timeout)
    add_test(NAME ${name} COMMAND /usr/bin/python3 ${CMAKE_SOURCE_DIR}/scripts/${script})
    set_tests_properties(${name} PROPERTIES TIMEOUT ${timeout})
  endfunction()
  # scripts/bench-history's change-point detector on synthetic histories: detection and
  # false-alarm rates against their bounds (Debian's python3 with numpy and scipy).
  pgvar_add_python_test(bench_history_detector bench_history_test.py 120)
  # Its `run` bookkeeping (skip, --force, failed builds, whole lines after a crash) on a
  # throwaway git repository with a fake pgvar_bench: no build of pgvar.
  pgvar_add_python_test(bench_history_run bench_history_run_test.py 120)
  # Its callgrind_counts under valgrind on a tiny Google Benchmark binary (skipped without
  # valgrind): both shapes of benchmark function get an instruction count.
  pgvar_add_python_test(bench_history_callgrind bench_history_callgrind_test.py 300)
  # Its `find`: git bisect run, first parent, on toy git repositories, and end to end on a fake
  # project whose pgvar_bench is a shell script (no build of pgvar).
  pgvar_add_python_test(bench_history_bisect bench_history_bisect_test.py 300)
  # The bench tooling's package (scripts/pgvar_tools): the env manifests, the selection, the
  # gate's decision statistics, the worktree builder's command lines, the tables, the report check.
  pgvar_add_python_test(bench_tools_unit bench_tools_test.py 120)
endif()

if(PGVAR_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  # The driver and the whole-sweep benchmarks in bench/, each env's own beside it (envs/<env>/).
  file(GLOB PGVAR_BENCH_SOURCES CONFIGURE_DEPENDS bench/*.cpp envs/*/*_bench.cpp)
  add_executable(pgvar_bench ${PGVAR_BENCH_SOURCES})
  target_link_libraries(pgvar_bench PRIVATE pgvar::core benchmark::benchmark)
  # Each env's bench manifest (envs/<env>/bench.json), compiled in: BM_Sweep runs their sweep cases.
  file(GLOB PGVAR_BENCH_MANIFESTS CONFIGURE_DEPENDS envs/*/bench.json)
  set(PGVAR_BENCH_MANIFESTS_TEXT "")
  foreach(manifest ${PGVAR_BENCH_MANIFESTS})
    set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${manifest})
    file(READ ${manifest} manifest_text)
    file(RELATIVE_PATH manifest_path ${CMAKE_SOURCE_DIR} ${manifest})
    string(APPEND PGVAR_BENCH_MANIFESTS_TEXT
           "    {\"${manifest_path}\", R\"pgvar_manifest(${manifest_text})pgvar_manifest\"},\n")
  endforeach()
  configure_file(bench/bench_manifests_text.h.in
                 ${CMAKE_BINARY_DIR}/generated/bench_manifests_text.h @ONLY)
  target_include_directories(pgvar_bench PRIVATE ${CMAKE_BINARY_DIR}/generated)
endif()

if(PGVAR_FUZZ)
  # One libFuzzer binary per src/fuzz/*_fuzz.cpp; scripts/fuzz runs them over their seed corpora
  # (src/fuzz/corpus/<name>/) and keeps what once crashed as regression inputs.
  file(GLOB PGVAR_FUZZ_SOURCES CONFIGURE_DEPENDS src/fuzz/*_fuzz.cpp)
  foreach(source ${PGVAR_FUZZ_SOURCES})
    get_filename_component(name ${source} NAME_WE)
    add_executable(${name} ${source})
    target_link_libraries(${name} PRIVATE pgvar::core)
    target_link_options(${name} PRIVATE -fsanitize=fuzzer)
    # Every seed and every input that once crashed, run once: a fixed regression test in ctest.
    if(PGVAR_BUILD_TESTS)
      set(inputs ${CMAKE_SOURCE_DIR}/src/fuzz/corpus/${name})
      if(EXISTS ${CMAKE_SOURCE_DIR}/src/fuzz/regressions/${name})
        list(APPEND inputs ${CMAKE_SOURCE_DIR}/src/fuzz/regressions/${name})
      endif()
      add_test(NAME ${name}_inputs COMMAND ${name} -runs=0 ${inputs})
    endif()
  endforeach()
endif()
