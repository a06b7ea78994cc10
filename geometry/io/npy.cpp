#include "geometry/io/npy.h"

#include <cctype>
#include <cstring>
#include <fstream>
#include <iterator>
#include <limits>
#include <optional>
#include <stdexcept>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"

#if defined(__BYTE_ORDER__) && __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "npy.cpp assumes a little-endian host"
#endif

namespace arapd::geometry {
namespace {

constexpr char kMagic[] = "\x93NUMPY";
constexpr std::size_t kMagicLength = 6;
constexpr std::size_t kAlignment = 64;  // numpy >= 1.14 aligns the data to 64 bytes

[[noreturn]] void fail(const std::string& path, const std::string& message) {
  throw InputError("read_npy: '" + path + "' " + message);
}

template <typename T>
constexpr NpyDtype dtype_of();
template <>
constexpr NpyDtype dtype_of<float>() {
  return NpyDtype::kFloat32;
}
template <>
constexpr NpyDtype dtype_of<double>() {
  return NpyDtype::kFloat64;
}
template <>
constexpr NpyDtype dtype_of<std::int32_t>() {
  return NpyDtype::kInt32;
}
template <>
constexpr NpyDtype dtype_of<std::int64_t>() {
  return NpyDtype::kInt64;
}
template <>
constexpr NpyDtype dtype_of<std::uint8_t>() {
  return NpyDtype::kUint8;
}

std::optional<NpyDtype> parse_descr(const std::string& descr) {
  if (descr == "<f4") return NpyDtype::kFloat32;
  if (descr == "<f8") return NpyDtype::kFloat64;
  if (descr == "<i4") return NpyDtype::kInt32;
  if (descr == "<i8") return NpyDtype::kInt64;
  if (descr == "|u1" || descr == "<u1") return NpyDtype::kUint8;
  return std::nullopt;
}

// The header is the repr of a Python dict with exactly the keys 'descr' (a string),
// 'fortran_order' (True/False) and 'shape' (a tuple of non-negative ints), in any order,
// possibly with a trailing comma, padded with spaces and ended by '\n'.
class HeaderParser {
 public:
  HeaderParser(const std::string& path, const std::string& text) : path_(path), text_(text) {}

  void parse(std::string& descr, bool& fortran_order, std::vector<std::int64_t>& shape) {
    bool have_descr = false, have_order = false, have_shape = false;
    expect('{');
    while (true) {
      skip_space();
      if (peek() == '}') break;
      const std::string key = parse_string();
      expect(':');
      if (key == "descr") {
        descr = parse_string();
        have_descr = true;
      } else if (key == "fortran_order") {
        fortran_order = parse_bool();
        have_order = true;
      } else if (key == "shape") {
        shape = parse_tuple();
        have_shape = true;
      } else {
        fail(path_, "has an unexpected header key '" + key + "'");
      }
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() == '}') break;
      error("',' or '}'");
    }
    ++pos_;
    skip_space();
    if (pos_ != text_.size()) error("the end of the header after '}'");
    if (!have_descr) fail(path_, "header has no 'descr' key");
    if (!have_order) fail(path_, "header has no 'fortran_order' key");
    if (!have_shape) fail(path_, "header has no 'shape' key");
  }

 private:
  [[noreturn]] void error(const std::string& expected) const {
    fail(path_, "has a malformed header: expected " + expected + " at character " +
                    std::to_string(pos_) + " of \"" + text_ + "\"");
  }
  char peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void skip_space() {
    while (pos_ < text_.size() && std::isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  void expect(char c) {
    skip_space();
    if (peek() != c) error(std::string("'") + c + "'");
    ++pos_;
  }
  std::string parse_string() {
    skip_space();
    const char quote = peek();
    if (quote != '\'' && quote != '"') error("a quoted string");
    const std::size_t end = text_.find(quote, pos_ + 1);
    if (end == std::string::npos) error("a closing quote");
    std::string s = text_.substr(pos_ + 1, end - pos_ - 1);
    pos_ = end + 1;
    return s;
  }
  bool parse_bool() {
    skip_space();
    if (text_.compare(pos_, 4, "True") == 0) {
      pos_ += 4;
      return true;
    }
    if (text_.compare(pos_, 5, "False") == 0) {
      pos_ += 5;
      return false;
    }
    error("True or False");
  }
  std::vector<std::int64_t> parse_tuple() {
    expect('(');
    std::vector<std::int64_t> dims;
    while (true) {
      skip_space();
      if (peek() == ')') break;
      if (!std::isdigit(static_cast<unsigned char>(peek()))) error("a non-negative integer");
      std::int64_t d = 0;
      while (std::isdigit(static_cast<unsigned char>(peek()))) {
        const int digit = peek() - '0';
        if (d > (std::numeric_limits<std::int64_t>::max() - digit) / 10)
          error("a smaller dimension");
        d = 10 * d + digit;
        ++pos_;
      }
      // Python 2 era files may write longs as "3L".
      if (peek() == 'L') ++pos_;
      dims.push_back(d);
      skip_space();
      if (peek() == ',') {
        ++pos_;
        continue;
      }
      if (peek() != ')') error("',' or ')'");
    }
    ++pos_;
    return dims;
  }

  const std::string& path_;
  const std::string& text_;
  std::size_t pos_ = 0;
};

std::string shape_string(const std::vector<std::int64_t>& shape) {
  std::string s = "(";
  for (std::size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) s += ", ";
    s += std::to_string(shape[i]);
  }
  if (shape.size() == 1) s += ",";
  return s + ")";
}

std::uint32_t read_le(const char* p, int bytes) {
  std::uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = (v << 8) | static_cast<unsigned char>(p[i]);
  return v;
}

}  // namespace

std::size_t npy_dtype_size(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32:
    case NpyDtype::kInt32:
      return 4;
    case NpyDtype::kFloat64:
    case NpyDtype::kInt64:
      return 8;
    case NpyDtype::kUint8:
      return 1;
  }
  return 0;
}

std::string npy_dtype_descr(NpyDtype dtype) {
  switch (dtype) {
    case NpyDtype::kFloat32:
      return "<f4";
    case NpyDtype::kFloat64:
      return "<f8";
    case NpyDtype::kInt32:
      return "<i4";
    case NpyDtype::kInt64:
      return "<i8";
    case NpyDtype::kUint8:
      return "|u1";
  }
  return "?";
}

std::int64_t NpyArray::num_elements() const {
  std::int64_t n = 1;
  for (const std::int64_t d : shape) n *= d;
  return n;
}

template <typename T>
T* NpyArray::data() {
  if (dtype_of<T>() != dtype) {
    throw std::logic_error("NpyArray::data: array holds " + npy_dtype_descr(dtype) + ", not " +
                           npy_dtype_descr(dtype_of<T>()));
  }
  return reinterpret_cast<T*>(bytes.data());
}

template <typename T>
const T* NpyArray::data() const {
  return const_cast<NpyArray*>(this)->data<T>();
}

std::vector<double> NpyArray::to_double() const {
  const std::size_t n = static_cast<std::size_t>(num_elements());
  std::vector<double> out(n);
  auto copy = [&](const auto* p) {
    for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<double>(p[i]);
  };
  switch (dtype) {
    case NpyDtype::kFloat32:
      copy(data<float>());
      break;
    case NpyDtype::kFloat64:
      copy(data<double>());
      break;
    case NpyDtype::kInt32:
      copy(data<std::int32_t>());
      break;
    case NpyDtype::kInt64:
      copy(data<std::int64_t>());
      break;
    case NpyDtype::kUint8:
      copy(data<std::uint8_t>());
      break;
  }
  return out;
}

template <typename T>
NpyArray make_npy_array(std::vector<std::int64_t> shape, const T* values) {
  NpyArray a;
  a.dtype = dtype_of<T>();
  a.shape = std::move(shape);
  const std::size_t n = static_cast<std::size_t>(a.num_elements());
  a.bytes.resize(n * sizeof(T));
  if (n > 0) std::memcpy(a.bytes.data(), values, n * sizeof(T));
  return a;
}

#define ARAPD_NPY_INSTANTIATE(T)               \
  template T* NpyArray::data<T>();             \
  template const T* NpyArray::data<T>() const; \
  template NpyArray make_npy_array<T>(std::vector<std::int64_t> shape, const T* values);
ARAPD_NPY_INSTANTIATE(float)
ARAPD_NPY_INSTANTIATE(double)
ARAPD_NPY_INSTANTIATE(std::int32_t)
ARAPD_NPY_INSTANTIATE(std::int64_t)
ARAPD_NPY_INSTANTIATE(std::uint8_t)
#undef ARAPD_NPY_INSTANTIATE

NpyArray read_npy(const std::string& path) {
  detail::require_nonempty_file("read_npy", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, "cannot be opened");
  const std::vector<char> file((std::istreambuf_iterator<char>(in)),
                               std::istreambuf_iterator<char>());
  if (file.size() < kMagicLength + 2 || std::memcmp(file.data(), kMagic, kMagicLength) != 0) {
    fail(path, "does not start with the .npy magic string \"\\x93NUMPY\"");
  }
  const int major = static_cast<unsigned char>(file[6]);
  const int minor = static_cast<unsigned char>(file[7]);
  if ((major != 1 && major != 2 && major != 3) || minor != 0) {
    fail(path, "has format version " + std::to_string(major) + "." + std::to_string(minor) +
                   ", expected 1.0, 2.0 or 3.0");
  }
  const std::size_t length_bytes = major == 1 ? 2 : 4;
  const std::size_t prefix = kMagicLength + 2 + length_bytes;
  if (file.size() < prefix) fail(path, "is truncated inside its header");
  const std::size_t header_length =
      read_le(file.data() + kMagicLength + 2, static_cast<int>(length_bytes));
  if (file.size() < prefix + header_length) {
    fail(path, "is truncated: the header needs " + std::to_string(header_length) +
                   " bytes but the file has " + std::to_string(file.size()) + " bytes");
  }
  const std::string header(file.data() + prefix, header_length);
  if (header.empty() || header.back() != '\n') fail(path, "has a header not ended by '\\n'");

  std::string descr;
  bool fortran_order = false;
  NpyArray array;
  HeaderParser(path, header).parse(descr, fortran_order, array.shape);
  if (fortran_order) {
    fail(path,
         "is in Fortran order (fortran_order: True); expected C order (save a "
         "np.ascontiguousarray of the array)");
  }
  const std::optional<NpyDtype> dtype = parse_descr(descr);
  if (!dtype) {
    const bool big = !descr.empty() && descr[0] == '>';
    fail(path, "has dtype '" + descr + "'" + (big ? " (big-endian)" : "") +
                   "; expected one of '<f4', '<f8', '<i4', '<i8', '|u1'");
  }
  array.dtype = *dtype;

  const std::size_t available = file.size() - prefix - header_length;
  const std::size_t element = npy_dtype_size(array.dtype);
  // Overflow-safe product: stop as soon as it exceeds what the file could hold.
  std::size_t expected = element;
  bool too_large = false;
  for (const std::int64_t d : array.shape) {
    if (d == 0) {
      expected = 0;
      too_large = false;
      break;
    }
    if (!too_large && expected > available / static_cast<std::size_t>(d)) too_large = true;
    if (!too_large) expected *= static_cast<std::size_t>(d);
  }
  if (too_large || expected > available) {
    fail(path, "is truncated: shape " + shape_string(array.shape) + " of " + descr + " needs " +
                   (too_large ? std::string("more") : std::to_string(expected)) +
                   " data bytes but the file has " + std::to_string(available));
  }
  if (expected < available) {
    fail(path, "does not match its header: shape " + shape_string(array.shape) + " of " + descr +
                   " needs " + std::to_string(expected) + " data bytes but the file has " +
                   std::to_string(available));
  }
  const auto begin = file.begin() + static_cast<std::ptrdiff_t>(prefix + header_length);
  array.bytes.assign(begin, file.end());
  return array;
}

void write_npy(const std::string& path, const NpyArray& array) {
  for (const std::int64_t d : array.shape) {
    if (d < 0) throw InputError("write_npy: '" + path + "': negative dimension in shape");
  }
  const std::size_t expected =
      static_cast<std::size_t>(array.num_elements()) * npy_dtype_size(array.dtype);
  if (array.bytes.size() != expected) {
    throw InputError("write_npy: '" + path + "': shape " + shape_string(array.shape) + " of " +
                     npy_dtype_descr(array.dtype) + " needs " + std::to_string(expected) +
                     " bytes, the array holds " + std::to_string(array.bytes.size()));
  }
  std::string header = "{'descr': '" + npy_dtype_descr(array.dtype) +
                       "', 'fortran_order': False, 'shape': " + shape_string(array.shape) + ", }";
  int major = 1;
  std::size_t prefix = kMagicLength + 2 + 2;
  if (prefix + header.size() + 1 > 65535) {
    major = 2;
    prefix = kMagicLength + 2 + 4;
  }
  const std::size_t total = prefix + header.size() + 1;
  header.append((kAlignment - total % kAlignment) % kAlignment, ' ');
  header.push_back('\n');

  std::string head(kMagic, kMagicLength);
  head.push_back(static_cast<char>(major));
  head.push_back(0);
  const std::uint32_t length = static_cast<std::uint32_t>(header.size());
  for (std::size_t i = 0; i < (major == 1 ? 2u : 4u); ++i) {
    head.push_back(static_cast<char>((length >> (8 * i)) & 0xff));
  }
  head += header;
  write_file_atomically(path, [&](std::ostream& out) {
    out.write(head.data(), static_cast<std::streamsize>(head.size()));
    out.write(array.bytes.data(), static_cast<std::streamsize>(array.bytes.size()));
  });
}

ShapeStack read_npy_shape_stack(const std::string& path) {
  const NpyArray a = read_npy(path);
  if (a.shape.size() != 3 || a.shape[2] != 3) {
    throw InputError("read_npy: '" + path + "' has shape " + shape_string(a.shape) +
                     ", expected (S, n, 3)");
  }
  if (a.dtype != NpyDtype::kFloat32 && a.dtype != NpyDtype::kFloat64) {
    throw InputError("read_npy: '" + path + "' has dtype '" + npy_dtype_descr(a.dtype) +
                     "', expected float32 ('<f4') or float64 ('<f8')");
  }
  ShapeStack stack(a.shape[0], a.shape[1]);
  if (a.dtype == NpyDtype::kFloat32) {
    if (!stack.data.empty()) {
      std::memcpy(stack.data.data(), a.bytes.data(), stack.data.size() * sizeof(float));
    }
  } else {
    const double* p = a.data<double>();
    for (std::size_t i = 0; i < stack.data.size(); ++i) stack.data[i] = static_cast<float>(p[i]);
  }
  return stack;
}

void write_npy_shape_stack(const std::string& path, const ShapeStack& stack) {
  if (stack.data.size() != static_cast<std::size_t>(3 * stack.num_shapes * stack.num_points)) {
    throw InputError(
        "write_npy: '" + path + "': the stack holds " + std::to_string(stack.data.size()) +
        " values, expected 3 * S * n = " + std::to_string(3 * stack.num_shapes * stack.num_points));
  }
  write_npy(path,
            make_npy_array<float>({stack.num_shapes, stack.num_points, 3}, stack.data.data()));
}

}  // namespace arapd::geometry
