dvs_add_test(test_core test_core.cpp test_safetensors.cpp)
