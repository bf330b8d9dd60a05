# Each area adds its programs in a file of its own, included here.
file(GLOB dvs_area_lists ${CMAKE_CURRENT_SOURCE_DIR}/*.cmake)
foreach(area_list ${dvs_area_lists})
  include(${area_list})
endforeach()
