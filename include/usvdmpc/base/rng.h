// Counter-based random streams (SPEC §12: common random numbers).
//
// A stream is named by a key (seed, trial, stream kind, and up to two more
// counters, e.g. fault index and step); its numbers depend on that key alone,
// never on how many numbers other streams drew, so trial k sees the same
// gusts, noise and draws in every cell, on any thread, in any order.
#pragma once

#include <cmath>
#include <cstdint>

namespace usvdmpc {

// SplitMix64 finaliser: a bijective 64-bit mixer.
inline uint64_t Mix64(uint64_t z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

enum class StreamKind : uint64_t {
  kDraws = 1,
  kGust = 2,
  kLinkNoise = 3,
  kSensing = 4,       // (vessel, step): the pose and velocity measured at a step
  kLowerSensing = 5,  // (vessel, step << 32 | period): the lower layer's velocity
  kMessageLoss = 6,   // (link, step): whether a message is lost
  kLatency = 7,       // (link, step): the delay of the message sent at a step
  kBurstChain = 8,    // (link, step): the Gilbert-Elliott state at a step
  kBurstLoss = 9,     // (link, step): whether the chain loses the message of a step
};

// xoshiro256** seeded from a mixed key.
class Rng {
 public:
  Rng(uint64_t seed, uint64_t trial, StreamKind kind, uint64_t a = 0, uint64_t b = 0) {
    uint64_t h = Mix64(seed);
    h = Mix64(h ^ trial);
    h = Mix64(h ^ static_cast<uint64_t>(kind));
    h = Mix64(h ^ a);
    h = Mix64(h ^ (b + 0x632be59bd9b4e019ULL));
    for (uint64_t& s : s_) s = h = Mix64(h);
  }

  uint64_t Next() {
    const uint64_t result = Rotl(s_[1] * 5, 7) * 9;
    const uint64_t t = s_[1] << 17;
    s_[2] ^= s_[0];
    s_[3] ^= s_[1];
    s_[1] ^= s_[2];
    s_[0] ^= s_[3];
    s_[2] ^= t;
    s_[3] = Rotl(s_[3], 45);
    return result;
  }

  // Uniform on [0, 1) with 53 random bits.
  double Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }

  // Uniform integer on [lo, hi], inclusive, without modulo bias.
  // The arithmetic is unsigned (two's complement), so no bounds overflow,
  // the full int64 range included.
  int64_t UniformInt(int64_t lo, int64_t hi) {
    const uint64_t range = static_cast<uint64_t>(hi) - static_cast<uint64_t>(lo) + 1;
    if (range == 0) return static_cast<int64_t>(Next());  // the full range
    const uint64_t limit = UINT64_MAX - UINT64_MAX % range;
    uint64_t x;
    do {
      x = Next();
    } while (x >= limit);
    return static_cast<int64_t>(static_cast<uint64_t>(lo) + x % range);
  }

  // Standard normal by Box-Muller (both values used).
  double Normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1;
    do {
      u1 = Uniform();
    } while (u1 <= 0.0);
    const double u2 = Uniform();
    const double radius = std::sqrt(-2.0 * std::log(u1));
    const double angle = 2.0 * 3.14159265358979323846 * u2;
    spare_ = radius * std::sin(angle);
    has_spare_ = true;
    return radius * std::cos(angle);
  }
  double Normal(double mean, double stddev) { return mean + stddev * Normal(); }

 private:
  static uint64_t Rotl(uint64_t x, int k) { return (x << k) | (x >> (64 - k)); }
  uint64_t s_[4];
  double spare_ = 0.0;
  bool has_spare_ = false;
};

}  // namespace usvdmpc
