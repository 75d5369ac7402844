// librpict_seed.so: gives Radiance's rpict (and rtrace) another random sequence per run,
// for the benchmarks only. Loaded with LD_PRELOAD, it replaces srand48: Radiance seeds
// drand48 with srandom(0) (rpmain.c, raycalls.c; random.h maps srandom to srand48) unless
// -u+ asks for pure Monte Carlo seeded by the clock, so every rpict run of a scene gives
// the same image, and a comparison against one such image compares against one draw of
// its noise. With RPICT_SEED=N the seed becomes Radiance's plus N; N = 0 or unset leaves
// rpict's own sequence (the same image as without this library). Written by hand: there
// is nothing to reuse for a one-function interposer.
#include <dlfcn.h>

#include <cstdlib>

extern "C" void srand48(long seed) {
  using Srand48 = void (*)(long);
  static const auto real = reinterpret_cast<Srand48>(::dlsym(RTLD_NEXT, "srand48"));
  long offset = 0;
  if (const char* text = std::getenv("RPICT_SEED")) offset = std::strtol(text, nullptr, 10);
  if (real) real(seed + offset);
}
