# Synthetic street benchmarks: scene layout and scanner throughput.
find_package(benchmark REQUIRED)
if(NOT TARGET xtl)
  add_library(xtl INTERFACE IMPORTED GLOBAL)
endif()
add_executable(dvs_bench_synth ${CMAKE_CURRENT_LIST_DIR}/bench_synth.cpp)
target_link_libraries(dvs_bench_synth PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt benchmark::benchmark)
dvs_use_precompiled(dvs_bench_synth)
