# dvs-forward end to end: good input gives the library's logits; bad input fails cleanly.
file(REMOVE_RECURSE ${dir})
file(MAKE_DIRECTORY ${dir})
execute_process(COMMAND ${helper} make ${dir} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "forward_case make failed")
endif()
execute_process(COMMAND ${forward} --model ${dir}/voxnet.safetensors --grids ${dir}/grids.npy --out ${dir}/logits.npy --batch 2
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "dvs-forward failed: ${err}")
endif()
execute_process(COMMAND ${helper} check ${dir} RESULT_VARIABLE rc)
if(NOT rc EQUAL 0)
  message(FATAL_ERROR "dvs-forward's logits differ from the library's")
endif()
execute_process(COMMAND ${forward} --model ${dir}/voxnet.safetensors --grids ${dir}/bad_grids.npy --out ${dir}/bad.npy
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "bad_grids.npy: grids have shape \\[3, 32, 32, 32, 1\\], the model needs \\(N, 1, 32, 32, 32\\)"
   OR EXISTS ${dir}/bad.npy)
  message(FATAL_ERROR "dvs-forward on misshapen grids: exit ${rc}, '${err}'")
endif()
execute_process(COMMAND ${forward} --model ${dir}/grids.npy --grids ${dir}/grids.npy --out ${dir}/bad.npy
                RESULT_VARIABLE rc ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "grids.npy")
  message(FATAL_ERROR "dvs-forward with a non-checkpoint model: exit ${rc}, '${err}'")
endif()
file(REMOVE_RECURSE ${dir})
