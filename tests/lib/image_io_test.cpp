// Image files and tone mapping: round trips, headers, atomic writes, bad files.
#include "rod/image/image_io.h"

#include <algorithm>
#include <bit>
#include <cmath>
#include <limits>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include <OpenImageIO/imageio.h>
#include <gtest/gtest.h>

#include "rod/image/tonemap.h"
#include "rod/view/view.h"
#include "test_paths.h"

namespace rod {
namespace {

namespace fs = std::filesystem;

Image random_image(int w, int h, unsigned seed, float max_value) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.0f, 1.0f);
  Image image(w, h);
  for (float& v : image.rgb) {
    const float x = u(rng);
    v = max_value * x * x * x;  // many small values, a few large
  }
  return image;
}

std::string file_bytes(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::vector<std::string> folder_entries(const fs::path& dir) {
  std::vector<std::string> names;
  for (const auto& e : fs::directory_iterator(dir)) names.push_back(e.path().filename().string());
  return names;
}

std::string header_text(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  std::string header, line;
  while (std::getline(in, line) && !line.empty()) header += line + "\n";
  return header;
}

// -------------------------------------------------------------------------------------
// Tone mapping against published values.

TEST(ToneMap, SrgbMatchesIec61966) {
  EXPECT_FLOAT_EQ(srgb_encode(0.0f), 0.0f);
  EXPECT_FLOAT_EQ(srgb_encode(1.0f), 1.0f);
  EXPECT_NEAR(srgb_encode(0.0031308f), 0.04045f, 1e-5);  // the two pieces meet
  EXPECT_NEAR(srgb_encode(0.18f), 0.46135f, 1e-4);       // 18% grey
  EXPECT_NEAR(srgb_encode(0.5f), 0.735357f, 1e-5);
  EXPECT_NEAR(srgb_encode(0.001f), 0.01292f, 1e-7);      // linear segment
  EXPECT_FLOAT_EQ(srgb_encode(2.0f), 1.0f);
  EXPECT_FLOAT_EQ(srgb_encode(std::nanf("")), 0.0f);
  for (float v : {0.0f, 0.002f, 0.04f, 0.2f, 0.7f, 1.0f})
    EXPECT_NEAR(srgb_decode(srgb_encode(v)), v, 1e-6) << v;
  EXPECT_EQ(to_8bit(0.5f / 255.0f - 1e-4f), 0);
  EXPECT_EQ(to_8bit(0.5f / 255.0f + 1e-4f), 1);
  EXPECT_EQ(to_8bit(1.0f), 255);
  EXPECT_EQ(to_8bit(-3.0f), 0);
}

TEST(ToneMap, Srgb8GivesTheCodeOfThePowFormulaForEveryFloatTried) {
  // Against to_8bit(srgb_encode(v)) computed with the pow: one float in 61 of [0, 1] by
  // bit pattern (17 million), every float within 300 of each step, and the odd values.
  const auto direct = [](float v) { return to_8bit(srgb_encode(v)); };
  std::size_t differ = 0;
  const std::uint32_t one = std::bit_cast<std::uint32_t>(1.0f);
  for (std::uint32_t b = 0; b <= one; b += 61) differ += srgb8(std::bit_cast<float>(b)) != direct(std::bit_cast<float>(b));
  for (int k = 1; k <= 255; ++k) {
    // The smallest float of code k, by a search of its own over the values.
    float lo = 0, hi = 1;
    for (int i = 0; i < 200; ++i) {
      const float mid = lo + (hi - lo) / 2;
      (direct(mid) >= k ? hi : lo) = mid;
    }
    const auto step = std::bit_cast<std::uint32_t>(hi);
    for (std::uint32_t b = step - 300; b <= step + 300; ++b)
      differ += srgb8(std::bit_cast<float>(b)) != direct(std::bit_cast<float>(b));
  }
  EXPECT_EQ(differ, 0u);
  for (float v : {-1.0f, -0.0f, 1.5f, 1e30f, std::numeric_limits<float>::infinity(),
                  -std::numeric_limits<float>::infinity(), std::nanf(""), std::numeric_limits<float>::denorm_min()})
    EXPECT_EQ(srgb8(v), direct(v)) << v;
}

TEST(ToneMap, ReinhardCompressesLuminance) {
  // Grey 1 has brightness 1 (Radiance's weights sum to 1): L / (1 + L) = 0.5.
  const Rgb grey = reinhard(Rgb(1.0f));
  EXPECT_NEAR(grey.r, 0.5f, 1e-6);
  EXPECT_NEAR(grey.b, 0.5f, 1e-6);
  // With white point W, L = W maps to exactly 1.
  const Rgb white = reinhard(Rgb(4.0f), 4.0f);
  EXPECT_NEAR(white.g, 1.0f, 1e-6);
  // Hue is kept: channel ratios unchanged.
  const Rgb c = reinhard(Rgb{3.0f, 1.5f, 0.75f});
  EXPECT_NEAR(c.r / c.g, 2.0f, 1e-5);
  EXPECT_NEAR(c.g / c.b, 2.0f, 1e-5);
  EXPECT_TRUE(reinhard(Rgb(0.0f)).is_black());
  EXPECT_EQ(parse_tone_map("reinhard"), ToneMap::reinhard);
  EXPECT_FALSE(parse_tone_map("aces"));
}

// -------------------------------------------------------------------------------------
// Round trips

TEST(ImageIo, ExrRoundTripIsExact) {
  const auto dir = test::temp_dir("exr_round_trip");
  Image image = random_image(37, 23, 1, 1000.0f);
  image.set(0, 0, Rgb{1e-20f, 3.5e10f, 0.0f});
  WriteOptions options;
  options.view_line = "-vtv -vp 0 0 0";
  options.attributes = {{"rod:command", "rod render -x 37"}};
  ASSERT_TRUE(write_image(image, dir / "a.exr", options));
  auto back = read_image(dir / "a.exr");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_EQ(back->width, 37);
  ASSERT_EQ(back->height, 23);
  EXPECT_EQ(back->rgb, image.rgb);

  auto in = OIIO::ImageInput::open((dir / "a.exr").string());
  ASSERT_TRUE(in);
  EXPECT_EQ(in->spec().get_string_attribute("rod:view"), "-vtv -vp 0 0 0");
  EXPECT_EQ(in->spec().get_string_attribute("rod:command"), "rod render -x 37");
  EXPECT_EQ(in->spec().get_string_attribute("compression"), "none");  // see write_image
  EXPECT_EQ(in->spec().format, OIIO::TypeDesc::FLOAT);
  EXPECT_EQ(folder_entries(dir), std::vector<std::string>{"a.exr"});  // no temporary left
}

// RGBE keeps 8 bits of mantissa under a shared exponent: every channel is within 1/256
// of the pixel's largest channel after the reader's half-step rounding, 1/128 before.
void expect_rgbe_close(const Image& a, const Image& b, double relative) {
  ASSERT_EQ(a.width, b.width);
  ASSERT_EQ(a.height, b.height);
  for (int y = 0; y < a.height; ++y) {
    for (int x = 0; x < a.width; ++x) {
      const Rgb p = a.at(x, y), q = b.at(x, y);
      const double tol = relative * p.max_component() + 1e-30;
      for (int k = 0; k < 3; ++k)
        ASSERT_NEAR(q[k], p[k], tol) << "pixel " << x << "," << y << " channel " << k;
    }
  }
}

TEST(ImageIo, HdrRoundTripIsWithinRgbePrecision) {
  const auto dir = test::temp_dir("hdr_round_trip");
  // Widths below 8 are written flat, 8..32767 run-length encoded; constant rows make runs.
  for (int width : {1, 7, 8, 9, 130, 300}) {
    Image image = random_image(width, 5, static_cast<unsigned>(width), 50.0f);
    for (int x = 0; x < width; ++x) image.set(x, 2, Rgb{0.25f, 0.5f, 1.0f});  // a run
    for (int x = 0; x < width; x += 2) image.set(x, 3, Rgb(0.0f));             // alternating
    image.set(0, 4, Rgb{-1.0f, std::nanf(""), 2.0f});  // negative and NaN write as 0
    const fs::path file = dir / ("w" + std::to_string(width) + ".hdr");
    ASSERT_TRUE(write_image(image, file));
    auto back = read_image(file);
    ASSERT_TRUE(back) << back.error().message;
    image.set(0, 4, Rgb{0.0f, 0.0f, 2.0f});
    expect_rgbe_close(image, *back, 1.0 / 256);
  }
}

TEST(ImageIo, HdrHeaderCarriesViewExposureAndSoftware) {
  const auto dir = test::temp_dir("hdr_header");
  View view;
  view.vp = {1, 2, 3};
  view.vh = 60;
  auto ready = setup_view(view);
  ASSERT_TRUE(ready);
  WriteOptions options;
  options.view_line = view_string(*ready);
  options.attributes = {{"CAPDATE", "2024:01:01 00:00:00"}, {"EXPOSURE", "7"}};
  ASSERT_TRUE(write_image(Image(16, 9, Rgb(0.5f)), dir / "v.hdr", options));
  const std::string header = header_text(dir / "v.hdr");
  EXPECT_EQ(header.rfind("#?RADIANCE\n", 0), 0u) << header;
  EXPECT_NE(header.find("\nVIEW= -vtv -vp 1 2 3 -vd 0 1 0 -vu 0 0 1 -vh 60 -vv 45 -vo 0 -va 0 "
                        "-vs 0 -vl 0\n"),
            std::string::npos)
      << header;
  EXPECT_NE(header.find("\nEXPOSURE=1\n"), std::string::npos) << header;
  EXPECT_EQ(header.find("EXPOSURE=7"), std::string::npos) << "reserved keys are left out";
  EXPECT_NE(header.find("\nCAPDATE=2024:01:01 00:00:00\n"), std::string::npos) << header;
  EXPECT_NE(header.find("\nSOFTWARE=RoD "), std::string::npos) << header;
  EXPECT_NE(header.find("\nFORMAT=32-bit_rle_rgbe\n"), std::string::npos) << header;
  // The resolution line follows the empty line.
  std::ifstream in(dir / "v.hdr", std::ios::binary);
  std::string line;
  while (std::getline(in, line) && !line.empty()) {
  }
  std::getline(in, line);
  EXPECT_EQ(line, "-Y 9 +X 16");
  // rpict -vf picture.hdr reads the view back from the header.
  auto back = read_view_file(dir / "v.hdr");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->vp, (Vec3d{1, 2, 3}));
  EXPECT_EQ(back->vh, 60);
}

std::string find_radiance_tool(const char* tool) {
  const fs::path bin = test::radiance_bin_dir(tool);
  return bin.empty() ? std::string() : (bin / tool).string();
}

/// The values Radiance's pvalue decodes from a picture, top row first.
std::vector<float> pvalue_floats(const std::string& pvalue, const fs::path& file,
                                 std::size_t count) {
  // -h: no header, -H: no resolution, -df: values only, as binary floats.
  const std::string cmd = "'" + pvalue + "' -h -H -df '" + file.string() + "'";
  std::vector<float> out(count + 1);
  FILE* p = popen(cmd.c_str(), "r");
  if (!p) return {};
  out.resize(std::fread(out.data(), sizeof(float), out.size(), p));
  pclose(p);
  return out;
}

TEST(ImageIo, PeerRadiancePvalueReadsOurHdr) {
  const std::string pvalue = find_radiance_tool("pvalue");
  if (pvalue.empty())
    GTEST_SKIP() << "Radiance's pvalue not found: set ROD_RADIANCE_BIN to pyradiance's bin folder";
  const auto dir = test::temp_dir("hdr_pvalue");
  for (int width : {5, 300}) {
    Image image = random_image(width, 4, 7, 20.0f);
    for (int x = 0; x < width; ++x) image.set(x, 1, Rgb{0.25f, 0.5f, 1.0f});
    const fs::path file = dir / ("p" + std::to_string(width) + ".hdr");
    ASSERT_TRUE(write_image(image, file));
    const std::vector<float> theirs = pvalue_floats(pvalue, file, image.rgb.size());
    ASSERT_EQ(theirs.size(), image.rgb.size());
    Image back(width, 4);
    back.rgb = theirs;
    expect_rgbe_close(image, back, 1.0 / 256);
    // Our reader decodes RGBE exactly as Radiance does.
    auto ours = read_image(file);
    ASSERT_TRUE(ours) << ours.error().message;
    EXPECT_EQ(ours->rgb, theirs);
  }
}

TEST(ImageIo, PeerRpictPictureReadsAsPvalueDoes) {
  const std::string pvalue = find_radiance_tool("pvalue");
  const auto scenes = test::shared_scenes_dir();
  if (pvalue.empty() || scenes.empty())
    GTEST_SKIP() << "needs Radiance's pvalue (ROD_RADIANCE_BIN) and the shared scenes";
  const fs::path picture = scenes / "cornell/rpict-ab8.hdr";
  if (!fs::exists(picture)) GTEST_SKIP() << picture << " not found";
  auto ours = read_image(picture);
  ASSERT_TRUE(ours) << ours.error().message;
  EXPECT_EQ(ours->width, 256);
  EXPECT_EQ(ours->height, 256);
  EXPECT_EQ(ours->rgb, pvalue_floats(pvalue, picture, ours->rgb.size()));
}

TEST(ImageIo, PngIsToneMappedSrgb) {
  const auto dir = test::temp_dir("png");
  Image image(5, 1);
  image.set(0, 0, Rgb(0.0f));
  image.set(1, 0, Rgb(0.18f));
  image.set(2, 0, Rgb(0.5f));
  image.set(3, 0, Rgb(1.0f));
  image.set(4, 0, Rgb(2.0f));
  ASSERT_TRUE(write_image(image, dir / "a.png"));
  WriteOptions half;
  half.exposure = 0.5f;
  ASSERT_TRUE(write_image(image, dir / "half.png", half));
  WriteOptions tone;
  tone.tonemap = ToneMap::reinhard;
  ASSERT_TRUE(write_image(image, dir / "reinhard.png", tone));

  const auto bytes = [](const fs::path& file) {
    auto in = OIIO::ImageInput::open(file.string());
    std::vector<unsigned char> px(15);
    EXPECT_TRUE(in && in->read_image(0, 0, 0, 3, OIIO::TypeDesc::UINT8, px.data()));
    std::vector<int> grey;
    for (int i = 0; i < 5; ++i) grey.push_back(px[static_cast<std::size_t>(3 * i)]);
    return grey;
  };
  // sRGB(0.18) = 0.4614 -> 118, sRGB(0.5) = 0.7354 -> 188 (IEC 61966-2-1).
  EXPECT_EQ(bytes(dir / "a.png"), (std::vector<int>{0, 118, 188, 255, 255}));
  EXPECT_EQ(bytes(dir / "half.png"), (std::vector<int>{0, 85, 137, 188, 255}));
  // Reinhard L / (1 + L), then sRGB: 0.18 -> 109, 0.5 -> 156, 1 -> 188, 2 -> 2/3 -> 213.
  EXPECT_EQ(bytes(dir / "reinhard.png"), (std::vector<int>{0, 109, 156, 188, 213}));

  // Reading linearises: within half an 8-bit step in sRGB.
  auto back = read_image(dir / "a.png");
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_NEAR(back->at(1, 0).g, 0.18f, 0.003f);
  EXPECT_NEAR(back->at(2, 0).r, 0.5f, 0.003f);
  EXPECT_FLOAT_EQ(back->at(3, 0).b, 1.0f);
  EXPECT_TRUE(write_image(image, dir / "a.jpeg"));
  EXPECT_TRUE(write_image(image, dir / "a.JPG"));
}

TEST(ImageIo, JpegGoesThroughTheOpenImageIoModuleAndReadsBackClose) {
  const auto dir = test::temp_dir("jpeg");
  // One flat colour: JPEG keeps a flat block's mean (its DC term), so what is left is the
  // rounding of the YCbCr conversion both ways, at most two 8-bit codes per channel.
  const Rgb colour{0.05f, 0.18f, 0.5f};
  Image image(16, 8);
  for (int y = 0; y < 8; ++y)
    for (int x = 0; x < 16; ++x) image.set(x, y, colour);
  ASSERT_TRUE(write_image(image, dir / "a.jpg"));
  auto back = read_image(dir / "a.jpg");
  ASSERT_TRUE(back) << back.error().message;
  ASSERT_EQ(back->width, 16);
  ASSERT_EQ(back->height, 8);
  for (int k = 0; k < 3; ++k)
    EXPECT_LE(std::abs(int(srgb8(back->at(5, 3)[k])) - int(srgb8(colour[k]))), 2) << "channel " << k;
  EXPECT_EQ(folder_entries(dir), std::vector<std::string>{"a.jpg"});
}

TEST(ImageIo, GreyFilesReadAsGreyRgb) {
  const auto dir = test::temp_dir("grey");
  const std::string file = (dir / "g.exr").string();
  auto out = OIIO::ImageOutput::create(file);
  ASSERT_TRUE(out);
  OIIO::ImageSpec spec(2, 1, 1, OIIO::TypeDesc::FLOAT);
  ASSERT_TRUE(out->open(file, spec));
  const float px[2] = {0.25f, 3.0f};
  ASSERT_TRUE(out->write_image(OIIO::TypeDesc::FLOAT, px));
  ASSERT_TRUE(out->close());
  auto back = read_image(file);
  ASSERT_TRUE(back) << back.error().message;
  EXPECT_EQ(back->at(1, 0), Rgb(3.0f));
  EXPECT_EQ(back->at(0, 0), Rgb(0.25f));
}

// -------------------------------------------------------------------------------------
// Failures

TEST(ImageIo, WriteToMissingFolderFailsAndLeavesNothing) {
  const auto dir = test::temp_dir("missing_folder");
  auto r = write_image(Image(4, 4), dir / "no/such/folder/a.exr");
  ASSERT_FALSE(r);
  EXPECT_NE(r.error().message.find("a.exr"), std::string::npos);
  EXPECT_FALSE(fs::exists(dir / "no"));
  EXPECT_TRUE(folder_entries(dir).empty());
}

TEST(ImageIo, FailedRenameRemovesTheTemporaryAndKeepsTheTarget) {
  const auto dir = test::temp_dir("failed_rename");
  for (const char* name : {"taken.hdr", "taken.exr"}) {
    fs::create_directories(dir / name / "inside");  // a folder where the file should go
    auto r = write_image(Image(4, 4, Rgb(1.0f)), dir / name);
    ASSERT_FALSE(r) << name;
    EXPECT_TRUE(fs::is_directory(dir / name / "inside"));
  }
  std::vector<std::string> entries = folder_entries(dir);
  std::sort(entries.begin(), entries.end());
  EXPECT_EQ(entries, (std::vector<std::string>{"taken.exr", "taken.hdr"}));
}

TEST(ImageIo, OverwriteReplacesTheWholeFile) {
  const auto dir = test::temp_dir("overwrite");
  ASSERT_TRUE(write_image(Image(64, 64, Rgb(1.0f)), dir / "a.hdr"));
  ASSERT_TRUE(write_image(Image(2, 2, Rgb(0.5f)), dir / "a.hdr"));
  auto back = read_image(dir / "a.hdr");
  ASSERT_TRUE(back);
  EXPECT_EQ(back->width, 2);
  EXPECT_EQ(folder_entries(dir), std::vector<std::string>{"a.hdr"});
}

TEST(ImageIo, UnsupportedExtensionListsTheSupportedOnes) {
  const auto dir = test::temp_dir("unsupported");
  auto r = write_image(Image(2, 2), dir / "a.tiff");
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().code, ErrorCode::unsupported);
  EXPECT_NE(r.error().message.find("a.tiff"), std::string::npos);
  EXPECT_NE(r.error().message.find("exr, hdr, pic, png, jpg, jpeg"), std::string::npos);
  EXPECT_FALSE(write_image(Image(2, 2), dir / "noextension"));
  EXPECT_TRUE(folder_entries(dir).empty());
  EXPECT_FALSE(write_image(Image(), dir / "empty.exr"));
}

TEST(ImageIo, BadFilesAreErrorsNamingTheFile) {
  const auto dir = test::temp_dir("bad_files");
  auto missing = read_image(dir / "missing.exr");
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::not_found);
  EXPECT_NE(missing.error().message.find("missing.exr"), std::string::npos);

  { std::ofstream(dir / "junk.exr") << "this is not an image at all"; }
  auto junk = read_image(dir / "junk.exr");
  ASSERT_FALSE(junk);
  EXPECT_NE(junk.error().message.find("junk.exr"), std::string::npos);

  // A truncated PNG: the header promises pixels that are not there.
  ASSERT_TRUE(write_image(random_image(64, 64, 3, 1.0f), dir / "full.png"));
  const std::string bytes = file_bytes(dir / "full.png");
  { std::ofstream(dir / "cut.png", std::ios::binary) << bytes.substr(0, bytes.size() / 2); }
  auto cut = read_image(dir / "cut.png");
  ASSERT_FALSE(cut);
  EXPECT_NE(cut.error().message.find("cut.png"), std::string::npos);

  // A truncated EXR (read through OpenEXR, not OpenImageIO): an error naming the file.
  ASSERT_TRUE(write_image(random_image(64, 64, 4, 1.0f), dir / "full.exr"));
  const std::string exr = file_bytes(dir / "full.exr");
  for (std::size_t keep : {std::size_t(8), std::size_t(300), exr.size() / 2, exr.size() - 1}) {
    { std::ofstream(dir / "cut.exr", std::ios::binary) << exr.substr(0, keep); }
    auto cut_exr = read_image(dir / "cut.exr");
    ASSERT_FALSE(cut_exr) << keep << " bytes";
    EXPECT_NE(cut_exr.error().message.find("cut.exr"), std::string::npos) << cut_exr.error().message;
  }

  // A header claiming more pixels than the limit is refused before any pixel is read.
  {
    std::ofstream(dir / "huge.hdr", std::ios::binary)
        << "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 40000 +X 40000\n";
  }
  auto huge = read_image(dir / "huge.hdr");
  ASSERT_FALSE(huge);
  EXPECT_EQ(huge.error().code, ErrorCode::limit_exceeded) << huge.error().message;
}

}  // namespace
}  // namespace rod
