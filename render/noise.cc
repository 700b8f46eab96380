#include "render/noise.h"

#include <cmath>

namespace headfit {

uint64_t Random::Next() {
  uint64_t z = (state_ += 0x9e3779b97f4a7c15ULL);
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

double Random::Uniform() { return static_cast<double>(Next() >> 11) * 0x1.0p-53; }

double Random::Gaussian() {
  double sum = 0.0;
  for (int i = 0; i < 12; ++i) sum += Uniform();
  return sum - 6.0;
}

uint64_t HashCombine(uint64_t a, uint64_t b) {
  Random random(a * 0x9e3779b97f4a7c15ULL ^ (b + 0x632be59bd9b4e019ULL));
  return random.Next();
}

namespace {

inline uint32_t HashLattice(int32_t x, int32_t y, int32_t z, uint32_t seed) {
  uint32_t h = seed * 0x27d4eb2du;
  h ^= static_cast<uint32_t>(x) * 0x8da6b343u;
  h ^= static_cast<uint32_t>(y) * 0xd8163841u;
  h ^= static_cast<uint32_t>(z) * 0xcb1ab31fu;
  h ^= h >> 16;
  h *= 0x7feb352du;
  h ^= h >> 15;
  h *= 0x846ca68bu;
  h ^= h >> 16;
  return h;
}

// Dot product of one of the 12 cube-edge gradients with (x, y, z).
inline double Gradient(uint32_t hash, double x, double y, double z) {
  switch (hash % 12u) {
    case 0:
      return x + y;
    case 1:
      return -x + y;
    case 2:
      return x - y;
    case 3:
      return -x - y;
    case 4:
      return x + z;
    case 5:
      return -x + z;
    case 6:
      return x - z;
    case 7:
      return -x - z;
    case 8:
      return y + z;
    case 9:
      return -y + z;
    case 10:
      return y - z;
    default:
      return -y - z;
  }
}

inline double Fade(double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); }
inline double Lerp(double a, double b, double t) { return a + t * (b - a); }

}  // namespace

double GradientNoise(double x, double y, double z, uint32_t seed) {
  const double fx = std::floor(x), fy = std::floor(y), fz = std::floor(z);
  const int32_t ix = static_cast<int32_t>(fx), iy = static_cast<int32_t>(fy),
                iz = static_cast<int32_t>(fz);
  const double dx = x - fx, dy = y - fy, dz = z - fz;
  const double u = Fade(dx), v = Fade(dy), w = Fade(dz);
  double corner[8];
  for (int c = 0; c < 8; ++c) {
    const int ox = c & 1, oy = (c >> 1) & 1, oz = (c >> 2) & 1;
    corner[c] = Gradient(HashLattice(ix + ox, iy + oy, iz + oz, seed), dx - ox, dy - oy, dz - oz);
  }
  const double x00 = Lerp(corner[0], corner[1], u), x10 = Lerp(corner[2], corner[3], u);
  const double x01 = Lerp(corner[4], corner[5], u), x11 = Lerp(corner[6], corner[7], u);
  return Lerp(Lerp(x00, x10, v), Lerp(x01, x11, v), w);
}

double FractalNoise(double x, double y, double z, int octaves, double gain, uint32_t seed) {
  double sum = 0.0, amplitude = 1.0, norm = 0.0, frequency = 1.0;
  for (int o = 0; o < octaves; ++o) {
    // Offsetting each octave keeps lattice zeros from lining up.
    sum += amplitude * GradientNoise(x * frequency + 17.3 * o, y * frequency - 9.1 * o,
                                     z * frequency + 5.7 * o, seed + 101u * o);
    norm += amplitude;
    amplitude *= gain;
    frequency *= 2.0;
  }
  return sum / norm;
}

}  // namespace headfit
