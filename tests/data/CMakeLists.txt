dvs_add_test(test_data
  test_class_map.cpp
  test_subsample.cpp
  test_spatial_index.cpp
  test_class_balanced_sampler.cpp
  test_augment.cpp
  test_voxelizer.cpp
  test_label_transfer.cpp)
