"""The fake project the bench tooling's tests build and measure in throwaway git repositories:
a CMakeLists.txt that copies a shell-script bench/pgvar_bench into the build directory, one that
fails to configure, and one with no pgvar_bench target. Shared by bench_history_run_test.py and
bench_history_bisect_test.py."""

CMAKE_OK = """cmake_minimum_required(VERSION 3.16)
project(fake NONE)
file(COPY bench/pgvar_bench DESTINATION ${CMAKE_BINARY_DIR}
     FILE_PERMISSIONS OWNER_READ OWNER_WRITE OWNER_EXECUTE)
add_custom_target(pgvar_bench)
"""
CMAKE_BROKEN = CMAKE_OK.replace("project(fake NONE)", 'project(fake NONE)\nmessage(FATAL_ERROR "broken")')
CMAKE_NO_BENCH = "cmake_minimum_required(VERSION 3.16)\nproject(fake NONE)\n"
