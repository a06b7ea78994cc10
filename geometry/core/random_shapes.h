#pragma once
// Seeded synthetic inputs for tests, benchmarks and demos: random rotations, points on a sphere
// and smooth non-rigid deformations (the generators of ../shared/bench/peers.py, so arapd-bench
// and the Python peers time comparable data). A small family in one header on purpose: they are
// always used together and are not algorithms of the method.

#include <random>

#include <Eigen/Core>

#include "geometry/core/types.h"

namespace arapd::geometry {

// A uniformly random proper rotation (det = +1): a normalized Gaussian quaternion.
Eigen::Matrix3d random_rotation(std::mt19937_64& rng);

// n points uniform on the unit sphere (normalized Gaussians), n by 3.
MatrixX3d sphere_points(Eigen::Index n, std::mt19937_64& rng);

// q = R (p + sum_{k < waves} (amplitude / waves) sin(w_k . p + phi_k) d_k), with w_k ~ 1.5 N(0, I),
// d_k unit random directions, phi_k uniform in [0, 2 pi) and R = random_rotation when rotate:
// smooth, low-frequency and non-rigid (peers.py smooth_deform). p: #P by 3, same units as the
// amplitude.
MatrixX3d smooth_deform(const MatrixX3d& p, std::mt19937_64& rng, double amplitude = 0.15,
                        int waves = 5, bool rotate = true);

}  // namespace arapd::geometry
