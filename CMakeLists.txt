cmake_minimum_required(VERSION 3.20)
project(dvs VERSION 0.1.0 DESCRIPTION "Multi-scale voxel CNN for point-cloud scene classification" LANGUAGES CXX)

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

string(COMPARE EQUAL "${CMAKE_SOURCE_DIR}" "${PROJECT_SOURCE_DIR}" DVS_TOP_LEVEL)
option(DVS_BUILD_TESTS "Build the dvs tests" ${DVS_TOP_LEVEL})
option(DVS_BUILD_EXAMPLES "Build the dvs example programs" ${DVS_TOP_LEVEL})
option(DVS_BUILD_BENCH "Build the dvs benchmarks" ${DVS_TOP_LEVEL})
option(DVS_NATIVE "Compile tests/examples/benches for this machine's CPU (-march=native)" ${DVS_TOP_LEVEL})

find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(xsimd REQUIRED)
# Debian 12's xsimd config names an `xtl` link dependency that libxsimd-dev does not install
# (xsimd 8 needs no xtl code); an empty stand-in keeps every link line valid.
if(NOT TARGET xtl)
  add_library(xtl INTERFACE IMPORTED GLOBAL)
endif()
find_package(nlohmann_json 3.10 REQUIRED)
find_package(Threads REQUIRED)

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
