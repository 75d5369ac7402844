#pragma once
/// Per-sample random numbers that depend only on (seed, frame, pixel, sample index),
/// never on the tile or the thread (DESIGN.md): the same image bit for bit for any
/// thread count and any tiling.
#include <cstdint>

namespace rod {

/// SplitMix64 finaliser (Steele et al. 2014): a strong 64-bit mix for seeding.
constexpr std::uint64_t mix64(std::uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

/// PCG32 (O'Neill 2014, XSH-RR) seeded from the sample's identity. Written by hand: it
/// is a dozen lines and Debian packages no PCG library that CMake can find.
class Sampler {
 public:
  Sampler(std::uint64_t seed, std::uint32_t frame, std::uint64_t pixel, std::uint32_t sample) {
    const std::uint64_t key =
        mix64(mix64(mix64(seed) ^ (std::uint64_t(frame) << 32 | sample)) ^ pixel);
    m_inc = (mix64(key ^ 0x9e3779b97f4a7c15ull) << 1) | 1u;
    m_state = 0;
    next_u32();
    m_state += key;
    next_u32();
  }

  std::uint32_t next_u32() {
    const std::uint64_t old = m_state;
    m_state = old * 6364136223846793005ull + m_inc;
    const auto xorshifted = std::uint32_t(((old >> 18u) ^ old) >> 27u);
    const auto rot = std::uint32_t(old >> 59u);
    return (xorshifted >> rot) | (xorshifted << ((32u - rot) & 31u));
  }

  /// Uniform in [0, 1): 24 random bits, so the result is never rounded up to 1.
  float next() { return float(next_u32() >> 8) * 0x1p-24f; }

 private:
  std::uint64_t m_state = 0;
  std::uint64_t m_inc = 1;
};

}  // namespace rod
