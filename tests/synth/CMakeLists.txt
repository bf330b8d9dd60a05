# Debian's xsimd package names an `xtl` link dependency that its libxsimd-dev does not install;
# an empty stand-in keeps the link line valid where the real xtl target is missing.
if(NOT TARGET xtl)
  add_library(xtl INTERFACE IMPORTED GLOBAL)
endif()
dvs_add_test(test_synth test_synth.cpp)
