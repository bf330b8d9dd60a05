dvs_add_test(test_io test_npy.cpp test_ply.cpp test_las.cpp test_las_copy.cpp test_text.cpp test_formats.cpp test_real_data.cpp)
