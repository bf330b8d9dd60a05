# Data pipeline benchmarks: subsampling, neighbourhood queries, voxelization, label transfer.
find_package(benchmark REQUIRED)
add_executable(dvs_bench_data ${CMAKE_CURRENT_LIST_DIR}/bench_data.cpp)
target_link_libraries(dvs_bench_data PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt benchmark::benchmark)
# The benchmark reads real scans with the data tests' small Oakland reader.
target_include_directories(dvs_bench_data PRIVATE ${PROJECT_SOURCE_DIR}/tests)
dvs_use_precompiled(dvs_bench_data)
