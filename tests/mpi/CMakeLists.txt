# Data-parallel training over MPI ranks: the same check on 1, 2 and 3 ranks (3: uneven shares).
# Open MPI refuses root and more ranks than cores unless told; CI runs as root on 2 cores.
add_executable(test_mpi_training test_mpi_training.cpp ${PROJECT_SOURCE_DIR}/tests/net/tiny_models.cpp)
target_link_libraries(test_mpi_training PRIVATE dvs::dvs dvs_project_flags dvs_prebuilt MPI::MPI_CXX)
target_include_directories(test_mpi_training PRIVATE ${PROJECT_SOURCE_DIR}/tests)
foreach(ranks 1 2 3)
  add_test(NAME test_mpi_training_${ranks}
           COMMAND ${MPIEXEC_EXECUTABLE} ${MPIEXEC_NUMPROC_FLAG} ${ranks} ${MPIEXEC_PREFLAGS}
                   $<TARGET_FILE:test_mpi_training> ${MPIEXEC_POSTFLAGS})
  set_tests_properties(test_mpi_training_${ranks} PROPERTIES
    ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1;DVS_THREADS=1")
endforeach()

# mpirun dvs train / classify against the same commands alone (the dvs program links MPI here).
if(TARGET dvs_cli)
  dvs_add_test(test_mpi_cli test_mpi_cli.cpp)
  target_compile_definitions(test_mpi_cli PRIVATE DVS_CLI_PROGRAM="$<TARGET_FILE:dvs_cli>"
                                                  DVS_MPIEXEC="${MPIEXEC_EXECUTABLE}")
  add_dependencies(test_mpi_cli dvs_cli)
  # One thread everywhere: the thread pool's sums are grouped by its thread count, and ranks on
  # one machine would otherwise take fewer threads than the process alone (cli/ranks.hpp).
  set_tests_properties(test_mpi_cli PROPERTIES
    ENVIRONMENT "OMPI_ALLOW_RUN_AS_ROOT=1;OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1;OMPI_MCA_rmaps_base_oversubscribe=1;DVS_THREADS=1")
endif()
