cmake_minimum_required(VERSION 3.20)
project(dvs VERSION 0.1.0 DESCRIPTION "Multi-scale voxel CNN for point-cloud scene classification" LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}" DVS_TOP_LEVEL)
option(DVS_BUILD_TESTS "Build the dvs tests" ${DVS_TOP_LEVEL})
option(DVS_BUILD_EXAMPLES "Build the dvs example programs" ${DVS_TOP_LEVEL})
option(DVS_BUILD_BENCH "Build the dvs benchmarks" ${DVS_TOP_LEVEL})
option(DVS_NATIVE "Compile tests/examples/benches for this machine's CPU (-march=native)" ${DVS_TOP_LEVEL})
# MPI (data-parallel training and classification, dvs/mpi/): AUTO links the `dvs` program with MPI
# (so that `mpirun dvs train` and `mpirun dvs classify` spread their work) and builds the MPI tests
# where MPI is found, ON requires it (CI), OFF never looks. The library itself never links MPI.
set(DVS_WITH_MPI AUTO CACHE STRING "MPI for the dvs program and the MPI tests: AUTO, ON or OFF")
set_property(CACHE DVS_WITH_MPI PROPERTY STRINGS AUTO ON OFF)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(xsimd REQUIRED)
# Debian 12's xsimd config names an `xtl` link dependency that libxsimd-dev does not install
# (xsimd 8 needs no xtl code); an empty stand-in keeps every link line valid.
if(NOT TARGET xtl)
  add_library(xtl INTERFACE IMPORTED GLOBAL)
endif()
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)
if(DVS_WITH_MPI STREQUAL "ON")
  find_package(MPI REQUIRED COMPONENTS CXX)
elseif(DVS_WITH_MPI STREQUAL "AUTO")
  find_package(MPI COMPONENTS CXX)
endif()

add_library(dvs INTERFACE)
add_library(dvs::dvs ALIAS dvs)
target_include_directories(dvs INTERFACE
  $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(dvs INTERFACE cxx_std_20)
target_link_libraries(dvs INTERFACE Eigen3::Eigen xsimd nlohmann_json::nlohmann_json Threads::Threads)

install(TARGETS dvs EXPORT dvsTargets)
install(DIRECTORY include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(EXPORT dvsTargets NAMESPACE dvs:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/dvs)
configure_package_config_file(cmake/dvsConfig.cmake.in ${PROJECT_BINARY_DIR}/dvsConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/dvs)
write_basic_package_version_file(${PROJECT_BINARY_DIR}/dvsConfigVersion.cmake COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/dvsConfig.cmake ${PROJECT_BINARY_DIR}/dvsConfigVersion.cmake
  DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/dvs)

# Flags for the project's own programs only; consumers of dvs::dvs choose their own.
add_library(dvs_project_flags INTERFACE)
target_compile_options(dvs_project_flags INTERFACE -Wall -Wextra -Wpedantic)
# GCC 12 flags its own AVX-512 intrinsic headers (as inlined by Eigen) with false
# maybe-uninitialized warnings under -march=native; they drown real ones.
if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  target_compile_options(dvs_project_flags INTERFACE -Wno-maybe-uninitialized)
endif()
if(DVS_NATIVE)
  target_compile_options(dvs_project_flags INTERFACE -march=native)
endif()

# What is compiled once for all the project's programs and tests instead of once per file that
# uses it (docs/performance.md "Build time"): the ready-made models' passes
# (include/dvs/net/prebuilt_models.hpp) and the library's non-template functions, its readers,
# writers, metrics and images (include/dvs/core/linkage.hpp). Every file of a program must see the
# same inline functions, so the tests are built with the programs' flags; DVS_ASSERT is checked in
# the sanitizer build (`make asan`), which runs the same tests without NDEBUG and, with
# -DDVS_PREBUILT_FUNCTIONS=OFF, the functions header-only, as the library's users compile them.
option(DVS_PREBUILT_MODELS "Compile the ready-made models once for the project's programs" ON)
option(DVS_PREBUILT_FUNCTIONS "Compile the library's non-template functions once for the project's programs" ON)
set(dvs_prebuilt_sources)
if(DVS_PREBUILT_MODELS)
  list(APPEND dvs_prebuilt_sources src/prebuilt_ms_dvs.cpp src/prebuilt_voxnet.cpp)
endif()
if(DVS_PREBUILT_FUNCTIONS)
  list(APPEND dvs_prebuilt_sources src/prebuilt_functions.cpp)
  # The one file that sees the functions' bodies: its macros differ from the shared precompiled
  # header's, so it parses the headers itself.
  set_source_files_properties(src/prebuilt_functions.cpp PROPERTIES
    COMPILE_DEFINITIONS DVS_DEFINE_PREBUILT_FUNCTIONS SKIP_PRECOMPILE_HEADERS ON)
endif()
if(dvs_prebuilt_sources)
  add_library(dvs_prebuilt STATIC ${dvs_prebuilt_sources})
  target_link_libraries(dvs_prebuilt PUBLIC dvs PRIVATE dvs_project_flags)
  target_compile_definitions(dvs_prebuilt PUBLIC
    $<$<BOOL:${DVS_PREBUILT_MODELS}>:DVS_PREBUILT_MODELS> $<$<BOOL:${DVS_PREBUILT_FUNCTIONS}>:DVS_PREBUILT_FUNCTIONS>)
  set_target_properties(dvs_prebuilt PROPERTIES EXCLUDE_FROM_ALL ON)
else()
  add_library(dvs_prebuilt INTERFACE)
  target_link_libraries(dvs_prebuilt INTERFACE dvs)
endif()

# One precompiled header for every program and test of the project: each file parses the
# standard library, Eigen, xsimd, nlohmann/json and dvs's own headers, ~13 s of its compile at -O3
# without it. Each file still includes what it uses; the header only makes those includes cheap.
# A file whose macros or flags differ from the header's gets a -Winvalid-pch warning and parses
# the headers as usual (slower, never wrong).
option(DVS_PRECOMPILED_HEADERS "Precompile the common headers of the project's programs and tests" ON)
set(dvs_common_headers
  <algorithm> <array> <atomic> <chrono> <cmath> <cstdint> <cstdio> <cstring> <filesystem> <fstream>
  <functional> <limits> <map> <memory> <mutex> <numeric> <optional> <random> <span> <sstream> <string>
  <string_view> <thread> <unordered_map> <vector>
  <Eigen/Core> <nlohmann/json.hpp> <xsimd/xsimd.hpp> <dvs/dvs.hpp>)
# Not doctest: its header registers a test suite in every file that includes it, so programs
# would need its runner. Not CLI11: its header defines global validator objects, whose classes'
# code every file that sees them compiles again (8 s a file at -O3, used or not).
# dvs_use_precompiled(<target>...): the targets reuse the shared header (their flags must match).
function(dvs_use_precompiled)
  if(DVS_PRECOMPILED_HEADERS)
    foreach(target ${ARGN})
      target_precompile_headers(${target} REUSE_FROM ${dvs_pch_owner})
    endforeach()
  endif()
endfunction()
# The header is built for dvs_prebuilt's models, whose flags every program shares (or, without
# them, for an empty stand-in: src/prebuilt_functions.cpp does not use it).
if(DVS_PRECOMPILED_HEADERS)
  target_compile_options(dvs_project_flags INTERFACE -Winvalid-pch)
  if(DVS_PREBUILT_MODELS)
    set(dvs_pch_owner dvs_prebuilt)
  else()
    add_library(dvs_pch OBJECT cmake/precompiled.cpp)
    target_link_libraries(dvs_pch PRIVATE dvs_prebuilt dvs_project_flags)
    set(dvs_pch_owner dvs_pch)
  endif()
  target_precompile_headers(${dvs_pch_owner} PRIVATE ${dvs_common_headers})
endif()

if(DVS_BUILD_TESTS)
  enable_testing()
endif()
# Examples first: some tests drive the example programs.
if(DVS_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(DVS_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(DVS_BUILD_BENCH)
  add_subdirectory(bench)
endif()
