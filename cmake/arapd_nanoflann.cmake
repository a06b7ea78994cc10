# nanoflann KD-trees (Debian: libnanoflann-dev), header-only.
find_package(nanoflann REQUIRED)
