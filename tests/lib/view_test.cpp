// Radiance's view model: hand-computed rays for every view type, option and view-file
// parsing, and a peer test against Radiance's own vwrays.
#include "rod/view/view.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "test_paths.h"

namespace rod {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDeg = kPi / 180.0;

View parse(const std::vector<std::string>& args) {
  View view;
  for (std::size_t i = 0; i < args.size();) {
    auto used = parse_view_option(args, i, view);
    EXPECT_TRUE(used.has_value()) << (used ? "" : used.error().message);
    if (!used || *used == 0) {
      ADD_FAILURE() << "not a view option: " << args[i];
      return view;
    }
    i += static_cast<std::size_t>(*used);
  }
  auto ready = setup_view(view);
  EXPECT_TRUE(ready.has_value()) << (ready ? "" : ready.error().message);
  return ready ? *ready : view;
}

double angle_between(const Vec3d& a, const Vec3d& b) {
  return std::acos(std::clamp(dot(normalize(a), normalize(b)), -1.0, 1.0));
}

void expect_near(const Vec3d& a, const Vec3d& b, double tol, const char* what) {
  EXPECT_NEAR(a.x, b.x, tol) << what;
  EXPECT_NEAR(a.y, b.y, tol) << what;
  EXPECT_NEAR(a.z, b.z, tol) << what;
}

// Default frame: forward +y, up +z, so right = forward x up = +x.
const Vec3d kForward{0, 1, 0}, kRight{1, 0, 0}, kUp{0, 0, 1};

TEST(View, PerspectiveCentreAndEdgesAreAtHalfTheViewAngles) {
  const View v = parse({"-vtv", "-vh", "60", "-vv", "40"});
  auto centre = view_ray(v, 0.5, 0.5);
  ASSERT_TRUE(centre);
  expect_near(centre->dir, kForward, 1e-12, "centre");
  EXPECT_TRUE(std::isinf(centre->tmax));
  auto right = view_ray(v, 1.0, 0.5);
  ASSERT_TRUE(right);
  EXPECT_NEAR(angle_between(right->dir, kForward), 30 * kDeg, 1e-12);
  EXPECT_GT(right->dir.x, 0);
  EXPECT_NEAR(right->dir.z, 0, 1e-12);
  auto top = view_ray(v, 0.5, 1.0);
  ASSERT_TRUE(top);
  EXPECT_NEAR(angle_between(top->dir, kForward), 20 * kDeg, 1e-12);
  EXPECT_GT(top->dir.z, 0);  // y = 1 is the TOP of the picture
  // Any point: the ray pierces the image plane at distance 1 where the picture is
  // 2 tan(vh/2) wide and 2 tan(vv/2) high.
  auto p = view_ray(v, 0.8, 0.3);
  ASSERT_TRUE(p);
  const Vec3d on_plane = p->dir / dot(p->dir, kForward);
  EXPECT_NEAR(on_plane.x, (0.8 - 0.5) * 2 * std::tan(30 * kDeg), 1e-12);
  EXPECT_NEAR(on_plane.z, (0.3 - 0.5) * 2 * std::tan(20 * kDeg), 1e-12);
  EXPECT_NEAR(length(p->dir), 1.0, 1e-14);
}

TEST(View, ShiftAndLiftMoveTheImageByWholeWidths) {
  const View plain = parse({"-vh", "50", "-vv", "30"});
  const View shifted = parse({"-vh", "50", "-vv", "30", "-vs", "0.5", "-vl", "-0.25"});
  auto a = view_ray(shifted, 0.5, 0.5);
  auto b = view_ray(plain, 1.0, 0.25);
  ASSERT_TRUE(a && b);
  expect_near(a->dir, b->dir, 1e-12, "shift");
}

TEST(View, PerspectiveClippingPlanesAreDistancesAlongTheViewDirection) {
  const View v = parse({"-vp", "1", "2", "3", "-vh", "70", "-vv", "50", "-vo", "0.5", "-va",
                        "4"});
  for (double x : {0.0, 0.3, 1.0}) {
    for (double y : {0.0, 0.7, 1.0}) {
      auto r = view_ray(v, x, y);
      ASSERT_TRUE(r);
      const Vec3d from_vp = r->org - Vec3d{1, 2, 3};
      EXPECT_NEAR(dot(from_vp, kForward), 0.5, 1e-12);
      const Vec3d end = r->org + r->dir * r->tmax - Vec3d{1, 2, 3};
      EXPECT_NEAR(dot(end, kForward), 4.0, 1e-12);
    }
  }
}

TEST(View, ParallelViewSizesAreWorldUnits) {
  const View v = parse({"-vtl", "-vp", "0", "0", "0", "-vh", "10", "-vv", "4", "-vo", "1",
                        "-va", "6"});
  auto r = view_ray(v, 1.0, 0.0);
  ASSERT_TRUE(r);
  expect_near(r->dir, kForward, 1e-14, "dir");
  expect_near(r->org, kRight * 5.0 - kUp * 2.0 + kForward * 1.0, 1e-12, "org");
  EXPECT_NEAR(r->tmax, 5.0, 1e-12);
}

TEST(View, HemisphericalFisheyeMapsImageRadiusToSine) {
  const View v = parse({"-vth", "-vh", "180", "-vv", "180"});
  auto edge = view_ray(v, 1.0, 0.5);
  ASSERT_TRUE(edge);
  expect_near(edge->dir, kRight, 1e-7, "edge");  // sqrt(0) at the rim: 1e-7 of rounding
  auto r = view_ray(v, 0.75, 0.5);  // sin(angle) = 2 (x - 0.5) sin(vh/2) = 0.5
  ASSERT_TRUE(r);
  EXPECT_NEAR(angle_between(r->dir, kForward), 30 * kDeg, 1e-12);
  EXPECT_FALSE(view_ray(v, 1.0, 1.0));  // a corner lies outside the hemisphere
  const View narrow = parse({"-vth", "-vh", "120", "-vv", "90"});
  auto n = view_ray(narrow, 0.5, 0.0);
  ASSERT_TRUE(n);
  EXPECT_NEAR(angle_between(n->dir, kForward), 45 * kDeg, 1e-12);
  EXPECT_LT(n->dir.z, 0);
}

TEST(View, AngularFisheyeMapsImageRadiusToAngle) {
  const View v = parse({"-vta", "-vh", "180", "-vv", "180"});
  auto r = view_ray(v, 0.75, 0.5);
  ASSERT_TRUE(r);
  EXPECT_NEAR(angle_between(r->dir, kForward), 45 * kDeg, 1e-12);
  auto d = view_ray(v, 0.75, 0.75);  // radius sqrt(2)/4 of the picture = 63.64 degrees
  ASSERT_TRUE(d);
  EXPECT_NEAR(angle_between(d->dir, kForward), std::sqrt(2.0) / 4 * 180 * kDeg, 1e-12);
  EXPECT_NEAR(d->dir.x, d->dir.z, 1e-12);
  const View full = parse({"-vta", "-vh", "360", "-vv", "360"});
  auto back = view_ray(full, 1.0, 0.5);
  ASSERT_TRUE(back);
  expect_near(back->dir, -kForward, 1e-7, "behind");
  EXPECT_FALSE(view_ray(full, 1.0, 1.0));
  auto centre = view_ray(full, 0.5, 0.5);
  ASSERT_TRUE(centre);
  expect_near(centre->dir, kForward, 1e-14, "centre");
}

TEST(View, CylindricalPanoramaIsAnglesAcrossAndHeightsUp) {
  const View v = parse({"-vtc", "-vh", "360", "-vv", "90"});
  for (double x : {0.0, 0.1, 0.375, 0.5, 0.9}) {
    for (double y : {0.0, 0.3, 1.0}) {
      auto r = view_ray(v, x, y);
      ASSERT_TRUE(r);
      const double phi = (x - 0.5) * 360 * kDeg;
      const Vec3d expected = normalize(kForward * std::cos(phi) + kRight * std::sin(phi) +
                                       kUp * ((y - 0.5) * 2 * std::tan(45 * kDeg)));
      expect_near(r->dir, expected, 1e-12, "cylinder");
    }
  }
}

TEST(View, PlanisphereIsStereographic) {
  // tan(angle / 2) = 2 (x - 0.5) tan(vh / 4)
  const View v = parse({"-vts", "-vh", "200", "-vv", "200"});
  auto edge = view_ray(v, 1.0, 0.5);
  ASSERT_TRUE(edge);
  EXPECT_NEAR(angle_between(edge->dir, kForward), 100 * kDeg, 1e-12);
  auto r = view_ray(v, 0.3, 0.5);
  ASSERT_TRUE(r);
  EXPECT_NEAR(angle_between(r->dir, kForward),
              2 * std::atan(2 * 0.2 * std::tan(50 * kDeg)), 1e-12);
  EXPECT_LT(r->dir.x, 0);
}

TEST(View, FisheyeClippingIsDistanceFromTheViewPoint) {
  for (const char* type : {"-vth", "-vta", "-vts"}) {
    const View v = parse({type, "-vp", "1", "1", "1", "-vh", "170", "-vv", "170", "-vo", "0.25",
                          "-va", "3"});
    auto r = view_ray(v, 0.2, 0.6);
    ASSERT_TRUE(r) << type;
    EXPECT_NEAR(length(r->org - Vec3d{1, 1, 1}), 0.25, 1e-12) << type;
    EXPECT_NEAR(length(r->org + r->dir * r->tmax - Vec3d{1, 1, 1}), 3.0, 1e-12) << type;
  }
}

TEST(View, PixelRayRowZeroIsTheTopRow) {
  const View v = parse({"-vh", "60", "-vv", "60"});
  const ImageSize size{4, 2};
  auto top_left = pixel_ray(v, size, 0, 0);
  auto expected = view_ray(v, 0.5 / 4, 1.5 / 2);
  ASSERT_TRUE(top_left && expected);
  expect_near(top_left->dir, expected->dir, 1e-15, "top-left");
  EXPECT_GT(top_left->dir.z, 0);
  EXPECT_LT(top_left->dir.x, 0);
  auto corner = pixel_ray(v, size, 3, 1, 1.0, 1.0);  // bottom-right corner of the image
  auto expected_corner = view_ray(v, 1.0, 0.0);
  ASSERT_TRUE(corner && expected_corner);
  expect_near(corner->dir, expected_corner->dir, 1e-15, "bottom-right");
}

TEST(View, PixelFootprintIsThePixelsWidthAcrossItsRays) {
  // Perspective, 60 degrees over 500 pixels: the centre pixel spans 2 tan 30 / 500 of the
  // image plane at unit distance, and its edge rays' unit directions are that far apart
  // (2h / sqrt(1 + h^2) for h = tan 30 / 500: 2e-9 less).
  const View v = parse({"-vh", "60", "-vv", "60"});
  const PixelFootprint c = pixel_footprint(v, {500, 500}, 250, 250);
  EXPECT_NEAR(c.angle, 2 * std::tan(30 * kDeg) / 500, 1e-8);
  EXPECT_NEAR(c.width, 0, 1e-12);
  // A corner pixel is narrower across its rays: its edges subtend less angle off-axis.
  EXPECT_LT(pixel_footprint(v, {500, 500}, 0, 0).angle, c.angle);
  // Parallel, 10 units over 100 pixels: 0.1 wide, no spread.
  const View l = parse({"-vtl", "-vh", "10", "-vv", "10"});
  const PixelFootprint p = pixel_footprint(l, {100, 100}, 3, 97);
  EXPECT_NEAR(p.width, 0.1, 1e-12);
  EXPECT_NEAR(p.angle, 0, 1e-15);
  // Beyond a fisheye's circle there are no rays: zeros.
  const View h = parse({"-vth", "-vh", "180", "-vv", "180"});
  const PixelFootprint out = pixel_footprint(h, {100, 100}, 0, 0);
  EXPECT_EQ(out.width, 0);
  EXPECT_EQ(out.angle, 0);
}

TEST(View, SetupRejectsBadViewsWithRadianceMessages) {
  const auto message = [](std::vector<std::string> args) {
    View view;
    for (std::size_t i = 0; i < args.size();) {
      auto used = parse_view_option(args, i, view);
      if (!used || *used == 0) return std::string("parse failed");
      i += static_cast<std::size_t>(*used);
    }
    auto ready = setup_view(view);
    return ready ? std::string("accepted") : ready.error().message;
  };
  EXPECT_EQ(message({"-vd", "0", "0", "1"}), "view up parallel to view direction");
  EXPECT_EQ(message({"-vd", "0", "0", "0"}), "zero view direction");
  EXPECT_EQ(message({"-vu", "0", "0", "0"}), "zero view up vector");
  EXPECT_EQ(message({"-vh", "180"}), "illegal horizontal view size");
  EXPECT_EQ(message({"-vv", "0"}), "illegal vertical view size");
  EXPECT_EQ(message({"-vth", "-vh", "181"}), "illegal horizontal view size");
  EXPECT_EQ(message({"-vta", "-vv", "361"}), "illegal vertical view size");
  EXPECT_EQ(message({"-vta", "-vh", "360", "-vv", "360"}), "accepted");
  EXPECT_EQ(message({"-vtc", "-vh", "360", "-vv", "179.9"}), "accepted");
  EXPECT_EQ(message({"-vts", "-vh", "360"}), "illegal horizontal view size");
  EXPECT_EQ(message({"-vo", "2", "-va", "1"}), "illegal fore/aft clipping plane");
  EXPECT_EQ(message({"-vo", "-1"}), "illegal fore/aft clipping plane");
  EXPECT_EQ(message({"-vtl", "-vh", "500", "-vv", "500"}), "accepted");
  View bad;
  bad.type = 'x';
  EXPECT_EQ(setup_view(bad).error().message, "unknown view type");
}

TEST(View, ParseOptionCountsWordsAndNamesBadValues) {
  const std::vector<std::string> args = {"-vtl", "-vp", "1", "-2.5", "+3e1", "-vh", "12",
                                         "-ab", "2"};
  View view;
  EXPECT_EQ(parse_view_option(args, 0, view).value(), 1);
  EXPECT_EQ(view.type, 'l');
  EXPECT_EQ(parse_view_option(args, 1, view).value(), 4);
  EXPECT_EQ(view.vp, (Vec3d{1, -2.5, 30}));
  EXPECT_EQ(parse_view_option(args, 5, view).value(), 2);
  EXPECT_EQ(view.vh, 12);
  EXPECT_EQ(parse_view_option(args, 7, view).value(), 0);  // -ab is not a view option

  const auto error = [](std::vector<std::string> a) {
    View v;
    auto r = parse_view_option(a, 0, v);
    return r ? std::string("ok") : r.error().message;
  };
  EXPECT_EQ(error({"-vp", "1", "2", "x"}), "-vp: expected 3 numbers, found \"x\"");
  EXPECT_EQ(error({"-vp", "x"}), "-vp: expected 3 numbers, found \"x\"");
  EXPECT_EQ(error({"-vd", "1", "2"}), "-vd: expected 3 numbers, found 2");
  EXPECT_EQ(error({"-vh"}), "-vh: expected a number, found nothing");
  EXPECT_EQ(error({"-vv", "nan"}), "-vv: expected a number, found \"nan\"");
  EXPECT_EQ(error({"-vtq"}), "-vtq: unknown view type 'q', expected one of v l c h a s");
  EXPECT_EQ(error({"-vf"}), "-vf: expected a view file name, found nothing");
  View v;
  auto missing = parse_view_option(std::vector<std::string>{"-vf", "/nonexistent/x.vf"}, 0, v);
  ASSERT_FALSE(missing);
  EXPECT_EQ(missing.error().code, ErrorCode::not_found);
  EXPECT_NE(missing.error().message.find("/nonexistent/x.vf"), std::string::npos);
}

TEST(View, ViewStringIsFprintviewFormat) {
  View view = parse({"-vtv", "-vp", "8", "36", "-27", "-vd", "-0.560723", "-0.233635",
                     "0.794358", "-vu", "0", "2", "0", "-vh", "39.9", "-vv", "27.5"});
  EXPECT_EQ(view_string(view),
            "-vtv -vp 8 36 -27 -vd -0.560723 -0.233635 0.794358 -vu 0 1 0 -vh 39.9 -vv 27.5 "
            "-vo 0 -va 0 -vs 0 -vl 0");
  // Radiance's precision: 7 digits for -vp/-vd, 5 for the angles.
  View precise = parse({"-vp", "1.23456789", "0", "0", "-vh", "39.3077", "-vv", "12.34567"});
  EXPECT_EQ(view_string(precise),
            "-vtv -vp 1.234568 0 0 -vd 0 1 0 -vu 0 0 1 -vh 39.308 -vv 12.346 -vo 0 -va 0 -vs 0 "
            "-vl 0");
  View round_trip;
  ASSERT_EQ(apply_view_line("VIEW= " + view_string(view), round_trip).value(), 10);
  EXPECT_EQ(view_string(round_trip), view_string(view));
}

TEST(View, ViewLinesAreRecognisedAsRadianceDoes) {
  EXPECT_TRUE(is_view_line("rview -vtv -vp 0 0 0"));
  EXPECT_TRUE(is_view_line("/usr/local/bin/rpict -vf x"));
  EXPECT_TRUE(is_view_line("VIEW= -vth"));
  EXPECT_TRUE(is_view_line("rvu -vtv"));
  EXPECT_FALSE(is_view_line("# rview -vtv"));
  EXPECT_FALSE(is_view_line("EXPOSURE=2"));
  View v;
  // Non-view options and their values are skipped, as by sscanview.
  EXPECT_EQ(apply_view_line("rpict -x 512 -vth -ab 2 -vh 100 scene.oct", v).value(), 2);
  EXPECT_EQ(v.type, 'h');
  EXPECT_EQ(v.vh, 100);
}

TEST(View, SharedViewFilesParse) {
  const auto scenes = test::shared_scenes_dir();
  if (scenes.empty()) GTEST_SKIP() << "shared scenes not found (set ROD_SHARED_SCENES)";
  auto cornell = read_view_file(scenes / "cornell/cornell.vf");
  ASSERT_TRUE(cornell) << cornell.error().message;
  EXPECT_EQ(cornell->vp, (Vec3d{0, 0, 3.9}));
  EXPECT_EQ(cornell->vd, (Vec3d{0, 0, -1}));
  EXPECT_EQ(cornell->vh, 39.3077);

  // VIEW= line without -vt or -vu: the defaults stay.
  auto inside = read_view_file(scenes / "women/test/renders/inside.vf");
  ASSERT_TRUE(inside) << inside.error().message;
  EXPECT_EQ(inside->type, 'v');
  EXPECT_EQ(inside->vu, (Vec3d{0, 0, 1}));
  EXPECT_EQ(inside->vp, (Vec3d{-0.2, 3.0728, 2.77765}));

  // Three lines: the last counts.
  auto living = read_view_file(scenes / "cabin/obj/cabin/vf/living2");
  ASSERT_TRUE(living) << living.error().message;
  EXPECT_EQ(living->vp, (Vec3d{26.8, 16.8, 5}));
  EXPECT_EQ(living->vd, (Vec3d{-0.662847, -0.740421, -0.111404}));

  // rpict's image size: cornell 256x256 stays square, office 200x150 becomes 200x135
  // (the sizes rpict printed, README of the shared scenes).
  auto c = setup_view(*cornell);
  ASSERT_TRUE(c);
  EXPECT_EQ(image_size(*c, 256, 256).x, 256);
  EXPECT_EQ(image_size(*c, 256, 256).y, 256);
  auto office = read_view_file(scenes / "office/office.vf").and_then(setup_view);
  ASSERT_TRUE(office);
  EXPECT_EQ(image_size(*office, 200, 150).x, 200);
  EXPECT_EQ(image_size(*office, 200, 150).y, 135);
  EXPECT_EQ(image_size(*office, 200, 150, 0).y, 150);
}

TEST(View, ImageSizeIsNormaspect) {
  // Aspect tan(20)/tan(30) = 0.6304: 100x100 -> 100x63; a tall request shrinks y.
  const View v = parse({"-vh", "60", "-vv", "40"});
  const double aspect = std::tan(20 * kDeg) / std::tan(30 * kDeg);
  EXPECT_NEAR(view_aspect(v), aspect, 1e-14);
  EXPECT_EQ(image_size(v, 100, 100).x, 100);
  EXPECT_EQ(image_size(v, 100, 100).y, static_cast<int>(100 * aspect + 0.5));
  // Wide request: x shrinks to y / aspect.
  EXPECT_EQ(image_size(v, 1000, 10).x, static_cast<int>(10 / aspect + 0.5));
  EXPECT_EQ(image_size(v, 1000, 10).y, 10);
  // Pixel aspect 2 (pixels twice as tall as wide): half as many rows.
  EXPECT_EQ(image_size(v, 100, 100, 2.0).y, static_cast<int>(100 * aspect / 2 + 0.5));
}

TEST(View, ViewFileHeaderEndsAtTheFirstEmptyLine) {
  const auto dir = test::temp_dir("view_file_header");
  {
    std::ofstream f(dir / "a.vf");
    f << "# comment\nrview -vtv -vh 30\nrpict -vv 20 -x 100\n\nrview -vh 99\n";
  }
  auto v = read_view_file(dir / "a.vf");
  ASSERT_TRUE(v) << v.error().message;
  EXPECT_EQ(v->vh, 30);
  EXPECT_EQ(v->vv, 20);
  {
    std::ofstream f(dir / "none.vf");
    f << "# nothing here\n-vtv -vh 30\n";
  }
  auto none = read_view_file(dir / "none.vf");
  ASSERT_FALSE(none);
  EXPECT_NE(none.error().message.find("none.vf"), std::string::npos);
  {
    std::ofstream f(dir / "bad.vf");
    f << "rview -vtv\nrview -vp 1 2 oops\n";
  }
  auto bad = read_view_file(dir / "bad.vf");
  ASSERT_FALSE(bad);
  EXPECT_NE(bad.error().message.find("bad.vf:2: -vp: expected 3 numbers, found \"oops\""),
            std::string::npos)
      << bad.error().message;
}

// ---------------------------------------------------------------------------------------
// Peer test: Radiance's vwrays prints the ray of every pixel (top row first, left to
// right; directions scaled to the aft plane when -va is set; zeros outside the view).

std::string find_vwrays() {
  const std::filesystem::path bin = test::radiance_bin_dir("vwrays");
  return bin.empty() ? std::string() : (bin / "vwrays").string();
}

std::string shell_quote(const std::string& s) {
  std::string out = "'";
  for (char c : s) out += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return out + "'";
}

std::vector<double> run_vwrays(const std::string& vwrays, const std::string& args,
                               std::size_t expected_doubles) {
  const std::string command = shell_quote(vwrays) + " -fd -pj 0 " + args;
  std::vector<double> out(expected_doubles + 1);
  FILE* p = popen(command.c_str(), "r");
  if (!p) return {};
  const std::size_t n = std::fread(out.data(), sizeof(double), out.size(), p);
  pclose(p);
  out.resize(n);
  return out;
}

struct PeerCase {
  std::vector<std::string> view_args;  // paths under the shared scenes start with "@"
  int x, y;
  double pa;
};

TEST(View, PeerMatchesRadianceVwrays) {
  const std::string vwrays = find_vwrays();
  if (vwrays.empty())
    GTEST_SKIP() << "Radiance's vwrays not found: set ROD_RADIANCE_BIN to pyradiance's bin "
                    "folder, or pip install pyradiance into bench/.venv";
  const auto scenes = test::shared_scenes_dir();
  std::vector<PeerCase> cases = {
      {{"-vtv", "-vp", "1", "2", "3", "-vd", "1", "2", "-3", "-vu", "0", "0", "2", "-vh", "70",
        "-vv", "50", "-vs", "0.3", "-vl", "-0.2", "-vo", "0.5", "-va", "30"},
       23, 17, 1},
      {{"-vtv", "-vh", "120", "-vv", "20"}, 31, 31, 0},
      {{"-vtl", "-vp", "1", "2", "3", "-vd", "1", "1", "0", "-vh", "10", "-vv", "5", "-vs",
        "0.2", "-vl", "-0.1", "-vo", "1", "-va", "20"},
       20, 20, 1},
      {{"-vth", "-vd", "0", "0", "-1", "-vu", "0", "1", "0", "-vh", "180", "-vv", "180", "-vo",
        "0.5", "-va", "10"},
       33, 33, 1},
      {{"-vth", "-vh", "150", "-vv", "120", "-vs", "0.1", "-vl", "0.05"}, 40, 30, 0},
      {{"-vta", "-vh", "360", "-vv", "360"}, 32, 32, 1},
      {{"-vta", "-vp", "0", "1", "0", "-vd", "1", "0", "0", "-vh", "180", "-vv", "120", "-vl",
        "0.2", "-vo", "0.1", "-va", "5"},
       27, 27, 1},
      {{"-vtc", "-vh", "360", "-vv", "60", "-vs", "0.1", "-vo", "0.3"}, 64, 16, 0},
      {{"-vtc", "-vh", "200", "-vv", "100", "-va", "3"}, 40, 40, 1},
      {{"-vts", "-vh", "200", "-vv", "200", "-va", "7"}, 25, 25, 1},
      {{"-vts", "-vh", "120", "-vv", "90", "-vs", "-0.2", "-vl", "0.1"}, 30, 30, 1},
  };
  if (!scenes.empty()) {
    for (const char* vf : {"cornell/cornell.vf", "office/office.vf",
                           "women/test/renders/inside.vf", "cabin/obj/cabin/vf/living2"})
      cases.push_back({{"-vf", "@" + std::string(vf)}, 40, 30, 1});
    cases.push_back({{"-vf", "@office/office.vf", "-vth", "-vh", "170", "-vs", "0.1"}, 20, 20, 1});
    cases.push_back({{"-vf", "@office/office.vf"}, 200, 150, 1});
  }
  for (const PeerCase& c : cases) {
    std::vector<std::string> args;
    std::string shell_args;
    for (const std::string& a : c.view_args) {
      const std::string resolved = a[0] == '@' ? (scenes / a.substr(1)).string() : a;
      args.push_back(resolved);
      shell_args += shell_quote(resolved) + " ";
    }
    std::string label = shell_args;
    View view;
    for (std::size_t i = 0; i < args.size();) {
      auto used = parse_view_option(args, i, view);
      ASSERT_TRUE(used && *used > 0) << label;
      i += static_cast<std::size_t>(*used);
    }
    auto ready = setup_view(view);
    ASSERT_TRUE(ready) << label << ready.error().message;
    const ImageSize size = image_size(*ready, c.x, c.y, c.pa);
    const std::string size_args = "-x " + std::to_string(c.x) + " -y " + std::to_string(c.y) +
                                  " -pa " + std::to_string(c.pa) + " ";

    // Resolution after normaspect, from vwrays -d.
    FILE* p = popen((shell_quote(vwrays) + " -d " + size_args + shell_args).c_str(), "r");
    ASSERT_NE(p, nullptr);
    int rx = 0, ry = 0;
    const int got = std::fscanf(p, "-x %d -y %d", &rx, &ry);
    pclose(p);
    ASSERT_EQ(got, 2) << label;
    EXPECT_EQ(size.x, rx) << label;
    EXPECT_EQ(size.y, ry) << label;

    const std::size_t n = static_cast<std::size_t>(rx) * static_cast<std::size_t>(ry);
    const std::vector<double> rays = run_vwrays(vwrays, size_args + shell_args, 6 * n);
    ASSERT_EQ(rays.size(), 6 * n) << label;
    int mismatches = 0, outside = 0, compared = 0;
    double worst = 0;
    for (int j = 0; j < ry; ++j) {
      for (int i = 0; i < rx; ++i) {
        const double* r = &rays[6 * (static_cast<std::size_t>(j) * rx + i)];
        const Vec3d org{r[0], r[1], r[2]}, dir{r[3], r[4], r[5]};
        const auto ours = pixel_ray(*ready, {rx, ry}, i, j);
        const bool theirs_outside = org == Vec3d{} && dir == Vec3d{};
        if (theirs_outside) ++outside;
        if (!ours || theirs_outside) {
          if (ours.has_value() == theirs_outside && ++mismatches <= 5)
            ADD_FAILURE() << label << " pixel " << i << "," << j << ": inside/outside differ";
          continue;
        }
        // With -va, vwrays scales the direction to reach the aft plane.
        const Vec3d our_dir = std::isinf(ours->tmax) ? ours->dir : ours->dir * ours->tmax;
        const double err = std::max(length(ours->org - org), length(our_dir - dir));
        ++compared;
        worst = std::max(worst, err);
        if (err > 1e-9 && ++mismatches <= 5)
          ADD_FAILURE() << label << " pixel " << i << "," << j << ": differs by " << err;
      }
    }
    EXPECT_EQ(mismatches, 0) << label;
    EXPECT_GT(compared, 0) << label;
    std::printf("vwrays %dx%d %s: %d rays compared, %d outside, largest difference %.3g\n", rx,
                ry, label.c_str(), compared, outside, worst);
    if (view.type == 'v' || view.type == 'l' || view.type == 'c') {
      EXPECT_EQ(outside, 0) << label;
    }
  }
}

// rpict writes the view it rendered into its header (fprintview): ours must read the same.
TEST(View, PeerViewStringMatchesRpictHeader) {
  namespace fs = std::filesystem;
  const std::string vwrays = find_vwrays();
  const fs::path bin = vwrays.empty() ? fs::path() : fs::path(vwrays).parent_path();
  if (bin.empty() || !fs::exists(bin / "rpict") || !fs::exists(bin / "oconv"))
    GTEST_SKIP() << "Radiance's rpict and oconv not found (ROD_RADIANCE_BIN)";
  const auto dir = test::temp_dir("view_rpict_header");
  {
    std::ofstream scene(dir / "s.rad");
    scene << "void plastic p 0 0 5 .5 .5 .5 0 0\np sphere s 0 0 4 0 0 0 1\n";
  }
  const std::string octree = (dir / "s.oct").string();
  ASSERT_EQ(std::system((shell_quote((bin / "oconv").string()) + " " +
                         shell_quote((dir / "s.rad").string()) + " > " + shell_quote(octree))
                            .c_str()),
            0);
  const std::vector<std::vector<std::string>> cases = {
      {"-vtv", "-vp", "123.456789", "0.000123456", "1e-9", "-vd", "0", "2", "0", "-vh",
       "39.3077", "-vv", "30"},
      {"-vth", "-vp", "8", "36", "-27", "-vd", "-0.560723", "-0.233635", "0.794358", "-vu", "0",
       "3", "0", "-vh", "170", "-vv", "100.123456", "-vo", "0.123456", "-va", "7.654321",
       "-vs", "0.0123456", "-vl", "-0.25"},
      {"-vtl", "-vp", "-1", "2", "-3", "-vd", "1", "1", "1", "-vh", "12.34567", "-vv", "1.5"},
      {"-vta", "-vh", "360", "-vv", "360", "-vd", "0.1", "0.2", "0.3"},
      {"-vtc", "-vh", "270", "-vv", "60"},
      {"-vts", "-vh", "200", "-vv", "100"},
  };
  for (const auto& args : cases) {
    std::string shell_args;
    for (const auto& a : args) shell_args += shell_quote(a) + " ";
    // rpict needs rayinit.cal, which pyradiance keeps in bin/../lib.
    const std::string cmd = "RAYPATH=.:" + shell_quote((bin.parent_path() / "lib").string()) +
                            " " + shell_quote((bin / "rpict").string()) + " -x 2 -y 2 " +
                            shell_args +
                            shell_quote(octree) + " 2>/dev/null";
    FILE* p = popen(cmd.c_str(), "r");
    ASSERT_NE(p, nullptr);
    std::string header;
    char line[4096];
    while (std::fgets(line, sizeof line, p) && line[0] != '\n') header += line;
    while (std::fgets(line, sizeof line, p)) {
    }
    pclose(p);
    const auto at = header.find("\nVIEW=");
    ASSERT_NE(at, std::string::npos) << shell_args << header;
    const std::string theirs = header.substr(at + 1, header.find('\n', at + 1) - at - 1);
    EXPECT_EQ("VIEW= " + view_string(parse(args)), theirs) << shell_args;
  }
}

}  // namespace
}  // namespace rod
