# The `dvs` command (docs/cli.md); the target is dvs_cli because `dvs` names the library.
# model_commands.cpp is the one file that instantiates every ready-made model through
# with_model(); keep other uses out of it to keep build times down. The two files compile as one
# (69 s, against 40 + 42 s apart: they share the readers and writers).
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
add_executable(dvs_cli ${CMAKE_CURRENT_LIST_DIR}/main.cpp ${CMAKE_CURRENT_LIST_DIR}/model_commands.cpp)
set_target_properties(dvs_cli PROPERTIES OUTPUT_NAME dvs UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 0)
target_link_libraries(dvs_cli PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt CLI11::CLI11 PNG::PNG)
dvs_use_precompiled(dvs_cli)
# Linked with MPI where it is found (DVS_WITH_MPI): a plain `dvs` initialises MPI only when a
# launcher started it (cli/ranks.hpp). The one file that includes <mpi.h> is ranks.hpp.
if(MPI_CXX_FOUND)
  target_link_libraries(dvs_cli PRIVATE MPI::MPI_CXX)
  target_compile_definitions(dvs_cli PRIVATE DVS_CLI_MPI=1)
endif()
