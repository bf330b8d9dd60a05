# The `dvs` command (docs/cli.md); the target is dvs_cli because `dvs` names the library.
# model_commands.cpp is the one file that instantiates every ready-made model through
# with_model(); keep other uses out of it to keep build times down.
find_package(CLI11 REQUIRED)
find_package(PNG REQUIRED)
add_executable(dvs_cli ${CMAKE_CURRENT_LIST_DIR}/main.cpp ${CMAKE_CURRENT_LIST_DIR}/model_commands.cpp)
set_target_properties(dvs_cli PROPERTIES OUTPUT_NAME dvs)
target_link_libraries(dvs_cli PRIVATE dvs::dvs dvs_project_flags CLI11::CLI11 PNG::PNG)
