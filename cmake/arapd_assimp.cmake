# assimp (Debian: libassimp-dev) for vertex-animated models (MD2) and other interchange formats.
# ARAPD_WITH_ASSIMP is ON by default and then required; OFF (scripts/gpu-build.sh, on a machine
# without assimp) builds geometry::import_md2 as a function that still checks the MD2 header and
# then throws InputError saying the build has no assimp. Nothing else in arapd uses assimp.
option(ARAPD_WITH_ASSIMP "Build the MD2 importer with assimp (libassimp-dev)" ON)
if(ARAPD_WITH_ASSIMP)
  find_package(assimp REQUIRED CONFIG)
else()
  message(STATUS "arapd: assimp OFF (ARAPD_WITH_ASSIMP=OFF): arapd-data import of MD2 models is unavailable")
endif()
