# OpenMP (GCC's libgomp) for batched, multi-threaded kernels.
find_package(OpenMP REQUIRED COMPONENTS CXX)
