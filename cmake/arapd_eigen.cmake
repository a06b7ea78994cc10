# Eigen 3 (Debian: libeigen3-dev).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
