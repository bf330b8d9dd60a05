dvs_add_test(test_data
  test_class_map.cpp
  test_subsample.cpp
  test_spatial_index.cpp
  test_class_balanced_sampler.cpp
  test_augment.cpp
  test_voxelizer.cpp
  test_label_transfer.cpp
  test_label_smoothing.cpp
  test_prior_correction.cpp
  test_prior_adaptation.cpp
  test_probability_average.cpp
  test_grid_view.cpp
  test_class_boundary.cpp
  SUITES real_data)
