# Runs the `dvs` program as a user would; needs the CLI target (built with the examples).
if(TARGET dvs_cli)
  dvs_add_test(test_cli test_cli.cpp)
  target_compile_definitions(test_cli PRIVATE DVS_CLI_PROGRAM="$<TARGET_FILE:dvs_cli>")
  add_dependencies(test_cli dvs_cli)
endif()
