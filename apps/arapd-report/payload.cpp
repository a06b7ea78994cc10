#include "apps/arapd-report/payload.h"

namespace arapd::apps::report {

std::string base64(const void* data, std::size_t size) {
  static const char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  const auto* in = static_cast<const unsigned char*>(data);
  std::string out;
  out.reserve((size + 2) / 3 * 4);
  std::size_t i = 0;
  for (; i + 2 < size; i += 3) {
    const std::uint32_t v = (in[i] << 16) | (in[i + 1] << 8) | in[i + 2];
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += kAlphabet[(v >> 6) & 63];
    out += kAlphabet[v & 63];
  }
  if (i < size) {
    const std::uint32_t v = (in[i] << 16) | (i + 1 < size ? in[i + 1] << 8 : 0);
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < size ? kAlphabet[(v >> 6) & 63] : '=';
    out += '=';
  }
  return out;
}

int Payload::add(const char* type, const void* data, std::size_t size) {
  buffers_.push_back({{"type", type}, {"data", base64(data, size)}});
  bytes_ += size;
  return static_cast<int>(buffers_.size()) - 1;
}

int Payload::add_vertices(const geometry::MatrixX3d& V) {
  const geometry::MatrixX3f f = V.cast<float>();
  return add("f32", f.data(), sizeof(float) * f.size());
}

int Payload::add_faces(const geometry::MatrixX3i& F) {
  for (const auto& [faces, index] : faces_)
    if (faces.rows() == F.rows() && faces == F) return index;
  const Eigen::Matrix<std::uint32_t, Eigen::Dynamic, 3, Eigen::RowMajor> u =
      F.cast<std::uint32_t>();
  const int index = add("u32", u.data(), sizeof(std::uint32_t) * u.size());
  faces_.emplace_back(F, index);
  return index;
}

int Payload::add_scalars(const std::vector<float>& values) {
  return add("f32", values.data(), sizeof(float) * values.size());
}

}  // namespace arapd::apps::report
