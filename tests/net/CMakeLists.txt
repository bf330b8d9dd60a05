dvs_add_test(test_net test_network_fixtures.cpp test_checkpoint.cpp test_training.cpp)
# Instantiates the full-size MS3_DVS, MS1_DVS and VoxNet on their own, so their build time shows.
dvs_add_test(test_models test_models.cpp)
