dvs_add_test(test_data
  test_class_map.cpp
  test_subsample.cpp)
