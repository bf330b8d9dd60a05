// The one file of this program that compiles the library's non-template functions.
#include <dvs/library_functions.hpp>
