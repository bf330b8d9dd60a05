dvs_add_test(test_eval
  test_confusion_matrix.cpp
  test_prior_shift.cpp)
