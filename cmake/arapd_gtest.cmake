# GoogleTest (Debian: libgtest-dev) and CTest test discovery.
find_package(GTest REQUIRED CONFIG)
include(GoogleTest)
