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
// serialized.
class OpenMeshErrorCapture {
 public:
  OpenMeshErrorCapture() : lock_(mutex()) {
    omerr().flush();
    omlog().flush();
    omerr().disconnect(std::cerr);
    omerr().connect(text_);
    omlog().disconnect(std::clog);  // OpenMesh's default target of omlog()
    omlog().disconnect(std::cerr);
    omlog().disconnect(std::cout);
    omlog().connect(log_);
  }
  ~OpenMeshErrorCapture() {
    omerr().flush();
    omlog().flush();
    omerr().disconnect(text_);
    omerr().connect(std::cerr);
    omlog().disconnect(log_);
    omlog().connect(std::clog);
  }
  std::string text() {
    omerr().flush();
    return text_.str();
  }

 private:
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  std::ostringstream text_;
  std::ostringstream log_;
};

}  // namespace arapd::geometry::detail
