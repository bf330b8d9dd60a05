# examples/train_ms3.cpp end to end on small data: it trains MS3_DVS one epoch on a PLY and a CSV
# street, classifies a third, and the output holds every input point with a class in range.
function(helper_must_pass)
  execute_process(COMMAND ${helper} ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "train_ms3_case ${ARGN}: exit ${rc}\n${out}${err}")
  endif()
endfunction()

file(REMOVE_RECURSE ${dir})
file(MAKE_DIRECTORY ${dir})
helper_must_pass(write ${dir})
execute_process(COMMAND ${example} --class-map synthetic_street --train ${dir}/train_a.ply ${dir}/train_b.csv
                        --classify ${dir}/test.ply -o ${dir}/classified.ply --run ${dir}/run
                        --epochs 1 --points-per-class 2 ${extra}
                RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
message(STATUS "${out}${err}")
if(NOT rc EQUAL 0 OR NOT out MATCHES "epoch 1/1: loss [0-9.]+" OR NOT out MATCHES "wrote ${dir}/classified.ply")
  message(FATAL_ERROR "train_ms3 failed: exit ${rc}")
endif()
foreach(f best.safetensors last.safetensors metrics.csv config.json)
  if(NOT EXISTS ${dir}/run/${f})
    message(FATAL_ERROR "train_ms3 left no ${f} in its run folder")
  endif()
endforeach()
helper_must_pass(check ${dir}/test.ply ${dir}/classified.ply 9)  # every input point, each classified
# A second run into the same folder must refuse (a run folder is never overwritten), and a bad
# option must fail with the usage.
execute_process(COMMAND ${example} --train ${dir}/train_a.ply --classify ${dir}/test.ply -o ${dir}/again.ply
                        --run ${dir}/run RESULT_VARIABLE rc ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "already holds a training run" OR EXISTS ${dir}/again.ply)
  message(FATAL_ERROR "train_ms3 into a used run folder: exit ${rc}, '${err}'")
endif()
execute_process(COMMAND ${example} --train ${dir}/train_a.ply --epochs two RESULT_VARIABLE rc ERROR_VARIABLE err)
if(rc EQUAL 0 OR NOT err MATCHES "--epochs takes a number, not 'two'")
  message(FATAL_ERROR "train_ms3 --epochs two: exit ${rc}, '${err}'")
endif()
file(REMOVE_RECURSE ${dir})
