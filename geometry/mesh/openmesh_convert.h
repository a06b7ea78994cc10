#pragma once
// Internal to arapd_geometry (included only by .cpp files): the OpenMesh mesh type used for I/O
// and conversions to and from TriMesh. Keeps OpenMesh out of every public header.

#include <iostream>
#include <mutex>
#include <sstream>
#include <string>

#include <OpenMesh/Core/IO/MeshIO.hh>
#include <OpenMesh/Core/Mesh/TriMesh_ArrayKernelT.hh>

#include "geometry/core/types.h"

namespace arapd::geometry::detail {

struct DoubleTraits : public OpenMesh::DefaultTraits {
  using Point = OpenMesh::Vec3d;
  using Normal = OpenMesh::Vec3d;
  VertexAttributes(OpenMesh::Attributes::Status);
  FaceAttributes(OpenMesh::Attributes::Status);
  EdgeAttributes(OpenMesh::Attributes::Status);
};
using OmMesh = OpenMesh::TriMesh_ArrayKernelT<DoubleTraits>;

// OpenMesh reports problems on its global error stream and chats on its log stream (e.g.
// "[OBJWriter] : write file"); while one call runs, errors are captured for the caller to turn
// into InputErrors and the log is dropped. OpenMesh's streams are global, so captures are
// serialized. The streams are redirected once, for the life of the process, into buffers that
// each capture empties: OpenMesh's disconnect() forgets a target without freeing it, so
// redirecting per call leaked 48 bytes a call (found by the read_mesh fuzzer, scripts/fuzz.sh).
class OpenMeshErrorCapture {
 public:
  OpenMeshErrorCapture() : lock_(mutex()) {
    Buffers& b = buffers();
    omerr().flush();
    omlog().flush();
    b.err.str("");
    b.log.str("");
  }
  ~OpenMeshErrorCapture() {
    omerr().flush();
    omlog().flush();
    buffers().log.str("");
  }
  std::string text() {
    omerr().flush();
    return buffers().err.str();
  }

 private:
  struct Buffers {
    std::ostringstream err, log;
    Buffers() {
      omerr().disconnect(std::cerr);
      omerr().connect(err);
      omlog().disconnect(std::clog);  // OpenMesh's default target of omlog()
      omlog().disconnect(std::cerr);
      omlog().disconnect(std::cout);
      omlog().connect(log);
    }
  };
  // Never destroyed: OpenMesh's global streams keep pointing at the buffers until exit.
  static Buffers& buffers() {
    static Buffers* b = new Buffers;
    return *b;
  }
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
};

}  // namespace arapd::geometry::detail
