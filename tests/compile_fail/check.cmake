# Compiles `source` twice: with -DDVS_EXPECT_OK it must compile (so the failure below is the one
# under test, not a typo), without it it must fail with every regex in `expect` (a ;-list).
separate_arguments(flags UNIX_COMMAND "${flags}")
execute_process(COMMAND ${compiler} ${flags} -DDVS_EXPECT_OK -fsyntax-only ${source}
                RESULT_VARIABLE ok_rc OUTPUT_VARIABLE ok_out ERROR_VARIABLE ok_err)
if(NOT ok_rc EQUAL 0)
  message(FATAL_ERROR "the control variant of ${source} does not compile:\n${ok_err}")
endif()
execute_process(COMMAND ${compiler} ${flags} -fsyntax-only ${source}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(rc EQUAL 0)
  message(FATAL_ERROR "${source} compiled, but it must fail")
endif()
foreach(pattern IN LISTS expect)
  if(NOT err MATCHES "${pattern}")
    message(FATAL_ERROR "${source} failed, but its diagnostics lack '${pattern}':\n${err}")
  endif()
endforeach()
