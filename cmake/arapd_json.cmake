# nlohmann/json (Debian: nlohmann-json3-dev), header-only.
find_package(nlohmann_json 3 REQUIRED CONFIG)
