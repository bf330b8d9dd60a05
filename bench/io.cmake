# I/O benchmarks: read and write speed of the point-file formats.
find_package(benchmark REQUIRED)
add_executable(dvs_bench_io ${CMAKE_CURRENT_LIST_DIR}/bench_io.cpp)
target_link_libraries(dvs_bench_io PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt benchmark::benchmark)
dvs_use_precompiled(dvs_bench_io)
