// Deterministic random numbers and procedural noise.
//
// Only integer hashing and + - * / and floor are used (no libm
// transcendentals, no std:: distributions, whose output differs between
// standard libraries), so a seed gives the same values on any platform.
#ifndef HEADFIT_RENDER_NOISE_H_
#define HEADFIT_RENDER_NOISE_H_

#include <cstdint>

namespace headfit {

// SplitMix64: a small, well-mixed generator with a fully specified output.
class Random {
 public:
  explicit Random(uint64_t seed) : state_(seed) {}
  uint64_t Next();
  // Uniform in [0, 1) with 53 random bits.
  double Uniform();
  double Uniform(double lo, double hi) { return lo + (hi - lo) * Uniform(); }
  // Approximately standard normal (Irwin-Hall sum of 12 uniforms), enough
  // for sensor noise and free of libm.
  double Gaussian();

 private:
  uint64_t state_;
};

// Mixes several integers into one well-distributed 64-bit value.
uint64_t HashCombine(uint64_t a, uint64_t b);

// Gradient (Perlin-style) noise in about [-1, 1], zero at lattice points.
double GradientNoise(double x, double y, double z, uint32_t seed);
// Sum of `octaves` gradient noises, each at twice the frequency and
// `gain` times the amplitude of the previous; normalised to about [-1, 1].
double FractalNoise(double x, double y, double z, int octaves, double gain, uint32_t seed);

inline double SmoothStep(double edge0, double edge1, double x) {
  double t = (x - edge0) / (edge1 - edge0);
  t = t < 0.0 ? 0.0 : (t > 1.0 ? 1.0 : t);
  return t * t * (3.0 - 2.0 * t);
}

}  // namespace headfit

#endif  // HEADFIT_RENDER_NOISE_H_
