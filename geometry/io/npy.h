#pragma once
// Reading and writing NumPy .npy files (format versions 1.0, 2.0 and 3.0; see numpy's
// "numpy.lib.format" documentation), so a dataset folder is usable from Python with np.load
// and arrays made with np.save can be imported.
//
// Supported: little-endian (or byte-order-free) dtypes '<f4', '<f8', '<i4', '<i8' and '|u1',
// C order, any rank (rank 0 is a scalar). Rejected with an InputError naming the file:
// Fortran order, big-endian or other dtypes, a bad magic string, a malformed header, a file
// shorter or longer than the header's shape says. Written files use version 1.0 (2.0 when the
// header does not fit in 65535 bytes), pad the header to a multiple of 64 bytes as numpy does,
// and are written under a temporary name and renamed.

#include <cstdint>
#include <string>
#include <vector>

#include "geometry/core/shape_stack.h"

namespace arapd::geometry {

enum class NpyDtype {
  kFloat32,  // '<f4'
  kFloat64,  // '<f8'
  kInt32,    // '<i4'
  kInt64,    // '<i8'
  kUint8,    // '|u1'
};

// Bytes per element (4, 8, 4, 8, 1).
std::size_t npy_dtype_size(NpyDtype dtype);
// The numpy descr string ("<f4", ...).
std::string npy_dtype_descr(NpyDtype dtype);

// A dense C-order array: shape[0] is the slowest axis. bytes holds num_elements() elements of
// dtype, little-endian (this library only builds on little-endian hosts).
struct NpyArray {
  NpyDtype dtype = NpyDtype::kFloat32;
  std::vector<std::int64_t> shape;  // empty for a scalar
  std::vector<char> bytes;          // num_elements() * npy_dtype_size(dtype) bytes

  // Product of shape (1 for a scalar).
  std::int64_t num_elements() const;

  // Typed access; T must match dtype (float, double, std::int32_t, std::int64_t,
  // std::uint8_t), otherwise std::logic_error.
  template <typename T>
  T* data();
  template <typename T>
  const T* data() const;

  // The elements converted to double (any dtype).
  std::vector<double> to_double() const;
};

// An array of the given shape and dtype T filled from values (num_elements values, C order).
template <typename T>
NpyArray make_npy_array(std::vector<std::int64_t> shape, const T* values);

// Reads the .npy file at path. Throws InputError naming the file for a missing, empty or
// truncated file, a bad magic string or version, a malformed header, an unsupported dtype,
// fortran_order True, or a data size that does not match the shape.
NpyArray read_npy(const std::string& path);

// Writes array to path atomically (temporary file + rename). Throws InputError when
// array.bytes does not match shape and dtype, OutputError (naming the reason) when the file cannot
// be written.
void write_npy(const std::string& path, const NpyArray& array);

// Reads an (S, n, 3) stack of points. float32 is taken as is, float64 is rounded to float32;
// other dtypes, other ranks or a last axis other than 3 throw InputError naming the file and the
// shape found. Values are not checked for NaN (the collection validation does that, naming the
// shape).
ShapeStack read_npy_shape_stack(const std::string& path);

// Writes stack as an (S, n, 3) float32 array (atomic).
void write_npy_shape_stack(const std::string& path, const ShapeStack& stack);

}  // namespace arapd::geometry
