// The cost of a pattern chain that a light source carries, per evaluation: the shared
// cabin's window illum, whose radiance is gensky's sky (skybright.cal) times the glass's
// transmission (winxmit.cal), evaluated towards many directions as the direct component
// evaluates it for each piece of each window. Also each pattern alone.
//
//   cal_bench RADIANCE_LIB [benchmark flags]
//
// RADIANCE_LIB: the folder with skybright.cal (pyradiance's lib: bench/setup_venv.sh).
#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "rod/scene/scene.h"
#include "rod/scene/scene_loader.h"

namespace {

std::filesystem::path g_lib;

// gensky 7 12 12 -a 52.53 -o 118.05 -m 105 -g .2 (the cabin's summerday), the window file
// of the cabin's daywindows, and one window.
constexpr const char* kSky = R"(
void brightfunc skyfunc
2 skybr skybright.cal
0
7 1 2.74e+01 3.01e+00 4.29e+00 -0.0302 -0.5493 0.8351
)";

constexpr const char* kWindow = R"(
skyfunc brightfunc winbright
2 winxmit winxmit.cal
0
0
winbright illum window_illum
0
0
3 .88 .88 .88
window_illum polygon win
0
0
12 5.5 0 3  5.5 0 6  10.5 0 6  10.5 0 3
)";

constexpr const char* kWinxmit = "winxmit = 1.018 * Rdot * (1 + (1 - Rdot*Rdot)^1.5);\n";

std::unique_ptr<rod::Scene> scene_of(const std::string& text) {
  const auto dir = std::filesystem::temp_directory_path() / "rod_cal_bench";
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "winxmit.cal") << kWinxmit;
  std::ofstream(dir / "one.cal") << "one = 1;\n";
  std::ofstream(dir / "scene.rad") << text;
  const std::string raypath = ".:" + g_lib.string();
  rod::LoadOptions options;
  options.working_dir = dir;
  options.xform_search_path = rod::search_path_from(raypath.c_str());
  const std::filesystem::path files[] = {dir / "scene.rad"};
  auto description = rod::load_scene_files(files, options);
  if (!description) {
    std::fprintf(stderr, "%s\n", description.error().message.c_str());
    return nullptr;
  }
  auto scene = rod::Scene::build(*description);
  if (!scene) {
    std::fprintf(stderr, "%s\n", scene.error().message.c_str());
    return nullptr;
  }
  return std::move(*scene);
}

// Directions from a room's points towards the window (y < 0: out through it), varied as
// the pieces of a window seen from around a room vary.
std::vector<rod::Vec3f> directions() {
  std::vector<rod::Vec3f> out;
  for (int i = 0; i < 64; ++i)
    for (int j = 0; j < 16; ++j) {
      const float a = 0.1f + 2.9f * float(i) / 64, b = 0.1f + 1.4f * float(j) / 16;
      out.push_back(rod::normalize(rod::Vec3f{std::cos(a) * std::cos(b), -std::sin(a) * std::cos(b), std::sin(b)}));
    }
  return out;
}

void window_emission(benchmark::State& state, const std::string& text) {
  auto scene = scene_of(text);
  if (!scene || scene->lights().empty()) {
    state.SkipWithError("scene did not build");
    return;
  }
  const rod::Light& light = scene->lights().front();
  const auto dirs = directions();
  const rod::Vec3f p{8, 0, 4.5f};
  std::size_t k = 0;
  double sum = 0;
  for (auto _ : state) {
    const rod::Rgb e = scene->emission(light, p, dirs[k], 4.0f);
    sum += e.g;
    k = (k + 1) % dirs.size();
  }
  benchmark::DoNotOptimize(sum);
  state.SetItemsProcessed(state.iterations());
}

void BM_WindowSkyTimesGlass(benchmark::State& state) { window_emission(state, std::string(kSky) + kWindow); }
void BM_WindowGlassOnly(benchmark::State& state) {
  window_emission(state, std::string("void brightfunc skyfunc\n2 one one.cal\n0\n0\n") + kWindow);
}
BENCHMARK(BM_WindowSkyTimesGlass);
BENCHMARK(BM_WindowGlassOnly);

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argv[1][0] == '-') {
    std::fprintf(stderr, "usage: cal_bench RADIANCE_LIB [benchmark flags]\n");
    return 2;
  }
  g_lib = std::filesystem::absolute(argv[1]);
  benchmark::Initialize(&argc, argv);
  benchmark::RunSpecifiedBenchmarks();
  return 0;
}
