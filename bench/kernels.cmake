find_package(benchmark REQUIRED)
add_executable(dvs_bench_kernels ${CMAKE_CURRENT_LIST_DIR}/bench_kernels.cpp)
target_link_libraries(dvs_bench_kernels PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt benchmark::benchmark)
dvs_use_precompiled(dvs_bench_kernels)
