dvs_add_test(test_pipeline
  test_classify_cloud.cpp
  test_train_network.cpp
  test_raster_image.cpp
  test_prior_tuning.cpp)
