// Trains the paper's MS3_DVS on labelled point files (PLY, CSV, LAS, ...) with the library API,
// then classifies a file with the best network, as `dvs train` and `dvs classify` do:
//   train_ms3 --class-map MAP --train a.ply [b.csv ...] --classify c.ply -o out.ply
//             [--epochs E --points-per-class N --run FOLDER --prior-exponent A]
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

#include <dvs/io/read_cloud.hpp>
#include <dvs/io/write_cloud.hpp>
#include <dvs/net/checkpoint.hpp>
#include <dvs/net/models.hpp>
#include <dvs/pipeline/prior_choice.hpp>
#include <dvs/pipeline/train_network.hpp>

static const char* usage =
    "usage: train_ms3 [--class-map MAP (default synthetic_street)] --train FILE... --classify FILE -o OUT\n"
    "                 [--epochs E] [--points-per-class N]\n"
    "                 [--run FOLDER (default train_ms3_run)] [--prior-exponent A (negative: chosen in training)]";

int main(int argc, char** argv) {
  dvs::TrainConfig config;  // the paper's settings (model MS3_DVS, 5/10/15 cm, Adam, augmentation)
  std::string input, output, run = "train_ms3_run";
  try {
    // By hand rather than with CLI11, which would double this file's compile time.
    for (int i = 1; i < argc; ++i) {
      const std::string option = argv[i];
      const auto value = [&] {
        if (i + 1 >= argc) dvs::fail("command line", option + " needs a value\n" + usage);
        return std::string(argv[++i]);
      };
      const auto number = [&] {
        const std::string v = value();
        char* end = nullptr;
        const double x = std::strtod(v.c_str(), &end);
        if (v.empty() || *end != '\0') dvs::fail("command line", option + " takes a number, not '" + v + "'");
        return x;
      };
      if (option == "--class-map") config.class_map = value();
      else if (option == "--train") do config.train_files.push_back(value()); while (i + 1 < argc && argv[i + 1][0] != '-');
      else if (option == "--classify") input = value();
      else if (option == "-o" || option == "--output") output = value();
      else if (option == "--run") run = value();
      else if (option == "--epochs") config.epochs = static_cast<dvs::index_t>(number());
      else if (option == "--points-per-class") config.points_per_class = static_cast<dvs::index_t>(number());
      else if (option == "--prior-exponent") config.prior_exponent = number();
      else dvs::fail("command line", "unknown option '" + option + "'\n" + usage);
    }
    if (config.train_files.empty() || input.empty() || output.empty())
      dvs::fail("command line", std::string("--train, --classify and -o are required\n") + usage);

    dvs::TrainHooks hooks;
    hooks.on_message = [](const std::string& m) { std::printf("%s\n", m.c_str()); };
    hooks.on_epoch = [&](const dvs::EpochRecord& r) {
      std::printf("epoch %lld/%lld: loss %.4f, training accuracy %.3f, %.1f samples/s, %.0f s\n",
                  static_cast<long long>(r.epoch), static_cast<long long>(config.epochs), r.loss, r.train_accuracy,
                  r.samples_per_second, r.seconds);
    };
    const dvs::TrainResult trained = dvs::train_network<dvs::MS3_DVS>(config, run, hooks);
    if (trained.prior_adapt_exponent >= 0.0)
      std::printf("best epoch %lld of %lld, prior correction: the cloud's own priors ^ %g\n", static_cast<long long>(trained.best_epoch),
                  static_cast<long long>(trained.epochs_done), trained.prior_adapt_exponent);
    else
      std::printf("best epoch %lld of %lld, prior correction: training frequencies ^ %g\n", static_cast<long long>(trained.best_epoch),
                  static_cast<long long>(trained.epochs_done), trained.prior_exponent);

    auto net = dvs::load_network<dvs::MS3_DVS>(dvs::SafetensorsFile::read(run + "/best.safetensors"));
    dvs::PointCloud cloud = dvs::read_cloud(input);
    cloud.choose_offset();  // float maths relative to the cloud's corner; the doubles are written back
    dvs::ClassifyConfig classify;  // 1 m cells refined at 0.5 and 0.25 m near class boundaries
    dvs::use_recorded_prior(net.info(), classify);  // the prior correction chosen in training
    const dvs::Classification result = dvs::classify_cloud(net, cloud, classify);

    if (cloud.has_labels()) cloud.set_attribute("label", {cloud.labels.begin(), cloud.labels.end()});
    cloud.labels = result.classes;  // written as the field `class`
    cloud.set_attribute("confidence", result.confidence);
    dvs::write_cloud(output, cloud);
    std::vector<long long> counts(static_cast<std::size_t>(net.num_classes()));
    for (const auto c : result.classes) ++counts[static_cast<std::size_t>(c)];
    for (std::size_t c = 0; c < counts.size(); ++c)
      std::printf("  %-16s %10lld points\n", net.info().class_names[c].c_str(), counts[c]);
    std::printf("wrote %s (%lld points)\n", output.c_str(), static_cast<long long>(cloud.size()));
  } catch (const dvs::error& e) {
    std::fprintf(stderr, "train_ms3: %s\n", e.what());
    return 1;
  }
}
