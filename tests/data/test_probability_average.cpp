#include <doctest/doctest.h>

#include <vector>

#include "dvs/data/probability_average.hpp"

TEST_CASE("average_probability_rows is the element-wise mean of its members, in any member order") {
  const std::vector<std::vector<float>> members{{0.5f, 0.5f, 1.0f, 0.0f}, {0.25f, 0.75f, 0.0f, 1.0f}, {0.0f, 1.0f, 0.5f, 0.5f}};
  const std::vector<float> mean = dvs::average_probability_rows(members, 2);
  const std::vector<float> expected{0.25f, 0.75f, 0.5f, 0.5f};
  REQUIRE(mean.size() == expected.size());
  for (std::size_t i = 0; i < mean.size(); ++i) CHECK(mean[i] == doctest::Approx(expected[i]).epsilon(1e-7));
  const std::vector<std::vector<float>> reversed{members[2], members[1], members[0]};
  CHECK(dvs::average_probability_rows(reversed, 2) == mean);
  // One member, or the same member twice: its own values, exactly.
  CHECK(dvs::average_probability_rows(std::vector<std::vector<float>>{members[0]}, 2) == members[0]);
  CHECK(dvs::average_probability_rows(std::vector<std::vector<float>>{members[1], members[1]}, 4) == members[1]);
}

TEST_CASE("average_probability_rows refuses what is not one set of rows per member") {
  CHECK_THROWS_AS(dvs::average_probability_rows(std::vector<std::vector<float>>{}, 2), dvs::error);
  CHECK_THROWS_WITH(dvs::average_probability_rows(std::vector<std::vector<float>>{{0.5f, 0.5f}, {1.0f, 0.0f, 0.0f, 1.0f}}, 2),
                    doctest::Contains("classification 2 has 4 probabilities where the first has 2"));
  CHECK_THROWS_WITH(dvs::average_probability_rows(std::vector<std::vector<float>>{{0.5f, 0.5f, 0.0f}}, 2),
                    doctest::Contains("3 values are not rows of 2 classes"));
  CHECK_THROWS_WITH(dvs::average_probability_rows(std::vector<std::vector<float>>{{0.5f, 0.5f}, {1.5f, -0.5f}}, 2),
                    doctest::Contains("classification 2, value 0: expected a probability in [0, 1]"));
  CHECK_THROWS_WITH(dvs::average_probability_rows(std::vector<std::vector<float>>{{0.5f, 0.5f}}, 0),
                    doctest::Contains("num_classes must be at least 1"));
}
