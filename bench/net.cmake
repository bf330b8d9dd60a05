find_package(benchmark REQUIRED)
add_executable(dvs_bench_net ${CMAKE_CURRENT_LIST_DIR}/bench_net.cpp)
target_link_libraries(dvs_bench_net PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt benchmark::benchmark)
dvs_use_precompiled(dvs_bench_net)
