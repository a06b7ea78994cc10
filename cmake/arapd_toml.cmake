# toml++ for the training configs (Debian: libtomlplusplus-dev; a shared library there).
find_package(tomlplusplus 3 REQUIRED CONFIG)
