// Writes a small classified cloud, reads it back and scores it: the readers, writers and metrics
// that a program of the user's links, here with the functions compiled once (prebuilt_functions.cpp).
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

#include <dvs/dvs.hpp>

int main() {
  const auto folder = std::filesystem::temp_directory_path() / ("dvs_consumer_" + std::to_string(::getpid()));
  std::filesystem::create_directories(folder);
  const std::string path = (folder / "cloud.ply").string();
  dvs::PointCloud cloud;
  for (int i = 0; i < 4; ++i) {
    cloud.x.push_back(0.5 * i);
    cloud.y.push_back(1.0);
    cloud.z.push_back(-0.25 * i);
    cloud.labels.push_back(i % 2);
  }
  dvs::write_cloud(path, cloud);
  const dvs::PointCloud back = dvs::read_cloud(path);
  std::filesystem::remove_all(folder);
  dvs::ConfusionMatrix scores(2);
  scores.add(cloud.labels, back.labels);
  if (back.size() != 4 || back.x[3] != 1.5 || back.z[2] != -0.5 || scores.mean_iou() != 1.0) {
    std::printf("read back %lld points, mIoU %g\n", static_cast<long long>(back.size()), scores.mean_iou());
    return EXIT_FAILURE;
  }
  std::printf("wrote and read back 4 points, mIoU 1\n");
  return EXIT_SUCCESS;
}
