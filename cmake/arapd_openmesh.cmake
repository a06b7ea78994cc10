# OpenMesh (Debian: libopenmesh-dev) for mesh I/O and, later, quadric decimation.
find_package(OpenMesh REQUIRED)
if(NOT TARGET OpenMeshCore)
  message(FATAL_ERROR "OpenMesh was found but exports no OpenMeshCore target; install libopenmesh-dev")
endif()
