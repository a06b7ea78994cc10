# CLI11 command-line parsing (Debian: libcli11-dev), header-only.
find_package(CLI11 REQUIRED CONFIG)
