#pragma once
// Internal pieces of the built-in families (geometry/body/body_family.h), shared by
// body_family.cpp, human_family.cpp and animal_family.cpp. Not part of the library's interface.

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "geometry/body/body_family.h"
#include "geometry/body/body_model.h"
#include "geometry/body/skeleton.h"

namespace arapd::geometry::detail {

inline constexpr double kFamilyPi = 3.14159265358979323846;
inline constexpr double kDegree = kFamilyPi / 180.0;

// Portable random numbers for the families: std::mt19937_64 is specified bit for bit, the
// standard distributions are not, so uniforms take the top 53 bits and normals use Box-Muller.
// The same seed gives the same family with every standard library.
class FamilyRng {
 public:
  explicit FamilyRng(std::uint64_t seed) : engine_(seed) {}
  // Uniform in [0, 1).
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  // Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  // Standard normal (Box-Muller, one value per call).
  double normal() {
    double u1 = uniform();
    while (u1 <= 0.0) u1 = uniform();
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kFamilyPi * u2);
  }

 private:
  std::mt19937_64 engine_;
};

// Marching-cubes resolution of a family's template: options.grid_resolution, or when 0 about
// four marching-cubes vertices per template vertex (100 samples along the longest axis give
// about 6000 for both families), at least 100 so the thinnest parts (fingers, tail tip: radii
// about one grid cell) stay resolved.
inline Index family_grid_resolution(const BodyFamilyOptions& options) {
  if (options.grid_resolution > 0) return options.grid_resolution;
  const double r = 100.0 * std::sqrt(static_cast<double>(options.vertices) / 1500.0);
  return static_cast<Index>(std::min(640.0, std::max(100.0, std::round(r))));
}

// An independent seed for stream `stream` of `seed` (splitmix64 finalizer over both), so the
// poses, the shape parameters and each point cloud draw from unrelated sequences.
std::uint64_t mix_seed(std::uint64_t seed, std::uint64_t stream);

// A family's model plus what its poses need.
struct FamilyRig {
  BodyModel model;
  // human: the clip's frames on model.skeleton (end-site joints included, zero rotation), root
  // translation and joint translations dropped; heading is removed later (human_poses).
  std::vector<Pose> frames;
  std::string source;  // free text for the manifest
};

// human_family.cpp: the body on the skeleton of options.bvh_path, scaled to options.height.
FamilyRig make_human_rig(const BodyFamilyOptions& options);
// options.count poses of the human rig and one name per pose (the clip frame it shows, or
// "random"); see human_family.cpp for subsampling and heading removal.
std::vector<Pose> human_poses(const FamilyRig& rig, const BodyFamilyOptions& options,
                              FamilyRng& rng, std::vector<std::string>* names);

// animal_family.cpp: the procedural quadruped.
FamilyRig make_animal_rig(const BodyFamilyOptions& options);
// options.count poses of the animal and one name per pose ("walk", "trot", "gallop" or "random" and
// the phase).
std::vector<Pose> animal_poses(const FamilyRig& rig, const BodyFamilyOptions& options,
                               FamilyRng& rng, std::vector<std::string>* names);

// The rotation whose Euler angles (radians, R = Rz(z) Ry(y) Rx(x)) are drawn uniformly within
// +-bound (radians per axis), as an axis-angle vector.
Eigen::Vector3d random_bounded_rotation(FamilyRng& rng, const Eigen::Vector3d& bound);

// Rounds every rotation to float32 and back, so params.npy (float32) reproduces the shapes.
void round_pose_to_float(Pose* pose);

}  // namespace arapd::geometry::detail
