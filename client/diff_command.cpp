// `rod diff TEST REFERENCE [--mask M]`: image metrics as JSON on stdout.
#include <cstdio>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "commands.h"
#include "rod/image/image_io.h"
#include "rod/metrics/metrics.h"

namespace rod::cli {

int run_diff(const std::vector<std::string>& args) {
  CLI::App app{"Compare a test image against a reference: RMSE, relMSE, bias, SSIM, max error.",
               "rod diff"};
  std::string test_file, reference_file, mask_file;
  app.add_option("test", test_file, "image under test (EXR, HDR, PNG)")->required();
  app.add_option("reference", reference_file, "reference image")->required();
  app.add_option("--mask", mask_file, "only pixels where the mask is > 0.5 count");
  try {
    std::vector<std::string> reversed(args.rbegin(), args.rend());
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : 2;
  }
  auto fail_with = [](const Error& e) {
    std::fprintf(stderr, "rod: error: %s\n", e.message.c_str());
    return exit_status(e);
  };
  auto test = read_image(test_file);
  if (!test) return fail_with(test.error());
  auto reference = read_image(reference_file);
  if (!reference) return fail_with(reference.error());
  Expected<Image> mask;
  if (!mask_file.empty()) {
    mask = read_image(mask_file);
    if (!mask) return fail_with(mask.error());
  }
  auto diff = compare_images(*test, *reference, mask_file.empty() ? nullptr : &*mask);
  if (!diff) return fail_with(diff.error());
  std::printf("%s\n", to_json(*diff).c_str());
  return 0;
}

}  // namespace rod::cli
