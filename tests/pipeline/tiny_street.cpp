// The tiny street network's passes, compiled once for the pipeline tests (tiny_street.hpp).
#include "tiny_street.hpp"

template struct dvs::ArchitecturePasses<dvs_test::TinyStreetNet>;
