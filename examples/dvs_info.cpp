// dvs-info: what a point file holds, as dvs reads it.
// Usage: dvs-info FILE [--label-field NAME] [--columns SPEC]
// Prints the format, point count, attributes (with their ranges), the bounding box in the file's
// own coordinates and the label histogram. Exit 0; on a bad file, exit 1 with one line on stderr
// that names the file and the problem.
#include <cstdio>
#include <string>

#include <CLI/CLI.hpp>

#include "dvs/io/read_cloud.hpp"
#include "dvs/pipeline/cloud_summary.hpp"

int main(int argc, char** argv) {
  CLI::App app{"Prints what a point file holds: format, points, attributes, bounding box, labels."};
  std::string path;
  dvs::ReadOptions options;
  app.add_option("file", path, "point file (.ply .las .csv .txt .xyz .pts .bin .npy .xyz_label_conf)")->required();
  app.add_option("--label-field", options.label_field, "name of the label field (default: class, label, scalar_class, classification, scalar_label)");
  app.add_option("--columns", options.columns, "column spec for text files, e.g. x,y,z,label,skip");
  CLI11_PARSE(app, argc, argv);

  try {
    std::printf("%s", dvs::describe_cloud(dvs::read_cloud(path, options), path).c_str());
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dvs-info: %s\n", e.what());
    return 1;
  }
  return 0;
}
