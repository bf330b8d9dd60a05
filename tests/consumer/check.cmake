# Installs dvs from the build tree into a fresh prefix, then configures, builds and runs a
# consumer project that finds it with find_package(dvs): the README example, and a program that
# writes, reads and scores a cloud with the library's functions compiled once.
file(REMOVE_RECURSE ${work})
execute_process(COMMAND ${CMAKE_COMMAND} --install ${build} --prefix ${work}/prefix RESULT_VARIABLE rc OUTPUT_QUIET)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "installing dvs failed")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} -S ${project} -B ${work}/build -DCMAKE_BUILD_TYPE=Release
                        -DCMAKE_PREFIX_PATH=${work}/prefix -DEXAMPLE_SOURCE=${example}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "configuring the consumer failed:\n${out}${err}")
endif()
execute_process(COMMAND ${CMAKE_COMMAND} --build ${work}/build RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "building the consumer failed:\n${out}${err}")
endif()
foreach(program consumer consumer_readers_prebuilt)
  execute_process(COMMAND ${work}/build/${program} RESULT_VARIABLE rc OUTPUT_VARIABLE out)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "${program} ran but failed (${rc}):\n${out}")
  endif()
  message(STATUS "${program}: ${out}")
endforeach()
file(REMOVE_RECURSE ${work})
