# dvs-forward: runs a checkpoint on NPY grids and writes the logits (how a port is checked
# against PyTorch, see tools/torch_reference.py check-forward).
find_package(CLI11 REQUIRED)
add_executable(dvs-forward ${CMAKE_CURRENT_LIST_DIR}/dvs_forward.cpp)
target_link_libraries(dvs-forward PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt_models CLI11::CLI11)
dvs_use_precompiled(dvs-forward)
