# Runs the `dvs` program as a user would; needs the CLI target (built with the examples).
# Under the sanitizers (a full-size network runs ~20x slower there) three cases of classification
# protocols are left to the Release run: the library code they drive (views, refinement, the
# default protocol) runs under the sanitizers in test_pipeline's test_classify_cloud, and these
# cases add only option parsing to it. They were 70 % of test_cli's 29 minutes there.
if(TARGET dvs_cli)
  set(dvs_cli_test_args)
  if(CMAKE_CXX_FLAGS MATCHES "-fsanitize")
    set(dvs_cli_test_args "--test-case-exclude=dvs classify --views*,dvs classify --refine*,dvs classify by default*")
  endif()
  dvs_add_test(test_cli test_cli.cpp ARGS ${dvs_cli_test_args})
  target_compile_definitions(test_cli PRIVATE DVS_CLI_PROGRAM="$<TARGET_FILE:dvs_cli>")
  add_dependencies(test_cli dvs_cli)
endif()
