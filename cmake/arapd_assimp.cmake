# assimp (Debian: libassimp-dev) for vertex-animated models (MD2) and other interchange formats.
find_package(assimp REQUIRED CONFIG)
