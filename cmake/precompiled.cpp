// Compiles a shared precompiled header (CMakeLists.txt, dvs_use_precompiled); holds no code.
