// Tests of read_npy / write_npy: round trips of every dtype and rank, hand-made files in
// numpy's layout (versions 1.0, 2.0, 3.0), interoperability with numpy itself both ways (skipped
// when /usr/bin/python3 has no numpy), and an InputError naming the file for every bad input.
#include "geometry/io/npy.h"

#include "geometry/temp_folder_test.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <string>
#include <vector>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;

bool python_has_numpy() {
  static const bool has = std::system("/usr/bin/python3 -c 'import numpy' >/dev/null 2>&1") == 0;
  return has;
}

class Npy : public testing::TempFolderTest {
 protected:
  void write_bytes(const std::string& name, const std::string& bytes) const {
    std::ofstream(path(name), std::ios::binary) << bytes;
  }
  std::string read_bytes(const std::string& name) const {
    std::ifstream in(path(name), std::ios::binary);
    return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  }

  // A file laid out as numpy lays it out: magic, version, header length, the header dict padded
  // with spaces and '\n' to a multiple of 64 bytes, then the data.
  static std::string npy_bytes(const std::string& dict, const std::string& data, int major = 1) {
    const std::size_t length_bytes = major == 1 ? 2 : 4;
    std::string header = dict;
    const std::size_t total = 8 + length_bytes + header.size() + 1;
    header.append((64 - total % 64) % 64, ' ');
    header += '\n';
    std::string out("\x93NUMPY", 6);
    out += static_cast<char>(major);
    out += '\0';
    for (std::size_t i = 0; i < length_bytes; ++i) {
      out += static_cast<char>((header.size() >> (8 * i)) & 0xff);
    }
    return out + header + data;
  }
  template <typename T>
  static std::string raw(const std::vector<T>& v) {
    return std::string(reinterpret_cast<const char*>(v.data()), v.size() * sizeof(T));
  }

  int python(const std::string& code) const {
    const std::string cmd = "cd '" + dir_.string() + "' && /usr/bin/python3 -c \"" + code + "\"";
    return std::system(cmd.c_str());
  }
};

template <typename T>
std::vector<T> iota_values(std::size_t n, double step) {
  std::vector<T> v(n);
  for (std::size_t i = 0; i < n; ++i) v[i] = static_cast<T>(static_cast<double>(i) * step);
  return v;
}

TEST_F(Npy, RoundTripsEveryDtypeAndRank) {
  const std::vector<std::vector<std::int64_t>> shapes = {{},     {0},    {1},       {7},
                                                         {2, 3}, {0, 3}, {3, 5, 3}, {2, 1, 2, 3}};
  for (const auto& shape : shapes) {
    std::int64_t n = 1;
    for (auto d : shape) n *= d;
    const auto count = static_cast<std::size_t>(n);
    std::vector<NpyArray> arrays = {
        make_npy_array<float>(shape, iota_values<float>(count, -0.25).data()),
        make_npy_array<double>(shape, iota_values<double>(count, 1.0 / 3.0).data()),
        make_npy_array<std::int32_t>(shape, iota_values<std::int32_t>(count, -7).data()),
        make_npy_array<std::int64_t>(shape, iota_values<std::int64_t>(count, 1e12).data()),
        make_npy_array<std::uint8_t>(shape, iota_values<std::uint8_t>(count, 3).data())};
    for (const NpyArray& a : arrays) {
      write_npy(path("a.npy"), a);
      const NpyArray b = read_npy(path("a.npy"));
      EXPECT_EQ(b.dtype, a.dtype);
      EXPECT_EQ(b.shape, a.shape);
      EXPECT_EQ(b.bytes, a.bytes) << npy_dtype_descr(a.dtype);
      EXPECT_EQ(b.num_elements(), n);
    }
  }
  EXPECT_EQ(files_in_dir(), 1u) << "no temporary files left behind";
}

TEST_F(Npy, WritesNumpysLayout) {
  const std::vector<float> v = iota_values<float>(6, 0.5);
  write_npy(path("a.npy"), make_npy_array<float>({2, 3}, v.data()));
  const std::string bytes = read_bytes("a.npy");
  ASSERT_GE(bytes.size(), 10u);
  EXPECT_EQ(bytes.substr(0, 6), std::string("\x93NUMPY", 6));
  EXPECT_EQ(bytes[6], 1);
  EXPECT_EQ(bytes[7], 0);
  const std::size_t header_length =
      static_cast<unsigned char>(bytes[8]) | (static_cast<unsigned char>(bytes[9]) << 8);
  EXPECT_EQ((10 + header_length) % 64, 0u) << "data aligned to 64 bytes as numpy does";
  const std::string header = bytes.substr(10, header_length);
  EXPECT_EQ(header.find("{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }"), 0u)
      << header;
  EXPECT_EQ(header.back(), '\n');
  EXPECT_EQ(bytes.size(), 10 + header_length + 6 * sizeof(float));
  EXPECT_EQ(bytes.substr(10 + header_length), raw(v));
}

TEST_F(Npy, ReadsVersions1To3AndAnyKeyOrder) {
  const std::vector<double> v = {1.5, -2.0, 3.25};
  const std::vector<std::string> dicts = {
      "{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }",
      "{'shape': (3,), 'fortran_order': False, 'descr': '<f8'}",
      "{\"descr\":\"<f8\",\"fortran_order\":False,\"shape\":(3L,)}",
  };
  for (int major : {1, 2, 3}) {
    for (const std::string& dict : dicts) {
      write_bytes("a.npy", npy_bytes(dict, raw(v), major));
      const NpyArray a = read_npy(path("a.npy"));
      ASSERT_EQ(a.dtype, NpyDtype::kFloat64) << dict;
      ASSERT_EQ(a.shape, std::vector<std::int64_t>{3}) << dict;
      EXPECT_EQ(a.to_double(), v) << dict;
    }
  }
  write_bytes("s.npy", npy_bytes("{'descr': '|u1', 'fortran_order': False, 'shape': (), }",
                                 std::string(1, '\x2a')));
  const NpyArray scalar = read_npy(path("s.npy"));
  EXPECT_TRUE(scalar.shape.empty());
  EXPECT_EQ(scalar.data<std::uint8_t>()[0], 42);
}

TEST_F(Npy, ShapeStackHelpers) {
  ShapeStack s(4, 5);
  for (std::size_t i = 0; i < s.data.size(); ++i) s.data[i] = 0.125f * static_cast<float>(i);
  write_npy_shape_stack(path("v.npy"), s);
  const ShapeStack r = read_npy_shape_stack(path("v.npy"));
  EXPECT_EQ(r.num_shapes, 4);
  EXPECT_EQ(r.num_points, 5);
  EXPECT_EQ(r.data, s.data);
  EXPECT_EQ(r.shape(2)(3, 1), s.data[3 * (5 * 2 + 3) + 1]);

  const std::vector<double> d = iota_values<double>(2 * 2 * 3, 0.1);
  write_npy(path("d.npy"), make_npy_array<double>({2, 2, 3}, d.data()));
  const ShapeStack rd = read_npy_shape_stack(path("d.npy"));
  for (std::size_t i = 0; i < d.size(); ++i) EXPECT_EQ(rd.data[i], static_cast<float>(d[i]));

  write_npy(path("bad.npy"), make_npy_array<float>({2, 6}, s.data.data()));
  expect_input_error([&] { read_npy_shape_stack(path("bad.npy")); }, "bad.npy", "(S, n, 3)");
  write_npy(path("int.npy"),
            make_npy_array<std::int32_t>({1, 2, 3}, iota_values<std::int32_t>(6, 1).data()));
  expect_input_error([&] { read_npy_shape_stack(path("int.npy")); }, "int.npy", "float32");
}

TEST_F(Npy, RejectsBadFilesNamingThem) {
  const std::string data = raw(iota_values<float>(6, 1.0));
  const std::string good = "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }";
  struct Case {
    std::string name;
    std::string bytes;
    std::string fragment;
  };
  const std::string full = npy_bytes(good, data);
  const std::vector<Case> cases = {
      {"empty.npy", "", "empty"},
      {"magic.npy", "\x93NUMPZ" + full.substr(6), "magic"},
      {"text.npy", "x,y,z\n1,2,3\n", "magic"},
      {"version.npy", full.substr(0, 6) + std::string("\x04\x00", 2) + full.substr(8), "version"},
      {"short_header.npy", full.substr(0, 40), "truncated"},
      {"short_data.npy", full.substr(0, full.size() - 5), "truncated"},
      {"long_data.npy", full + "xxxx", "does not match"},
      {"fortran.npy", npy_bytes("{'descr': '<f4', 'fortran_order': True, 'shape': (2, 3), }", data),
       "Fortran"},
      {"big_endian.npy",
       npy_bytes("{'descr': '>f4', 'fortran_order': False, 'shape': (2, 3), }", data),
       "big-endian"},
      {"complex.npy", npy_bytes("{'descr': '<c8', 'fortran_order': False, 'shape': (3,), }", data),
       "'<c8'"},
      {"malformed.npy",
       npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': [2, 3]}", data), "malformed"},
      {"negative.npy",
       npy_bytes("{'descr': '<f4', 'fortran_order': False, 'shape': (-2, 3)}", data), "malformed"},
      {"missing_key.npy", npy_bytes("{'descr': '<f4', 'shape': (2, 3), }", data), "fortran_order"},
      {"huge.npy",
       npy_bytes("{'descr': '<f8', 'fortran_order': False, 'shape': (4611686018427387904, 4), }",
                 data),
       "truncated"},
  };
  for (const Case& c : cases) {
    write_bytes(c.name, c.bytes);
    expect_input_error([&] { read_npy(path(c.name)); }, c.name, c.fragment);
  }
  expect_input_error([&] { read_npy(path("absent.npy")); }, "absent.npy", "does not exist");
}

TEST_F(Npy, WriteRejectsInconsistentArrayAndWritesNothing) {
  NpyArray a;
  a.dtype = NpyDtype::kFloat64;
  a.shape = {2, 3};
  a.bytes.resize(5 * 8);
  expect_input_error([&] { write_npy(path("a.npy"), a); }, "a.npy", "needs 48 bytes");
  EXPECT_EQ(files_in_dir(), 0u);
}

TEST_F(Npy, ReadsFilesWrittenByNumpy) {
  if (!python_has_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not found; skipping";
  ASSERT_EQ(python("import numpy as np; "
                   "a = np.arange(24).reshape(2, 3, 4); "
                   "np.save('f4.npy', (a * 0.5).astype('<f4')); "
                   "np.save('f8.npy', a / 3.0); "
                   "np.save('i4.npy', (a - 7).astype('<i4')); "
                   "np.save('i8.npy', (a * 10**11).astype('<i8')); "
                   "np.save('u1.npy', (a * 9 % 256).astype('|u1')); "
                   "np.save('scalar.npy', np.float32(2.5)); "
                   "np.save('empty.npy', np.zeros((0, 3), '<f4')); "
                   "np.lib.format.write_array(open('v2.npy', 'wb'), (a * 0.5).astype('<f4'), "
                   "version=(2, 0)); "
                   "np.save('fortran.npy', np.asfortranarray((a * 0.5).astype('<f4'))); "
                   "np.save('big.npy', (a * 0.5).astype('>f4'))"),
            0);
  const std::vector<std::int64_t> shape = {2, 3, 4};
  for (const char* name : {"f4.npy", "v2.npy"}) {
    const NpyArray a = read_npy(path(name));
    ASSERT_EQ(a.dtype, NpyDtype::kFloat32) << name;
    ASSERT_EQ(a.shape, shape) << name;
    for (int i = 0; i < 24; ++i) EXPECT_EQ(a.data<float>()[i], 0.5f * i) << name;
  }
  const NpyArray f8 = read_npy(path("f8.npy"));
  for (int i = 0; i < 24; ++i) EXPECT_EQ(f8.data<double>()[i], i / 3.0);
  const NpyArray i4 = read_npy(path("i4.npy"));
  for (int i = 0; i < 24; ++i) EXPECT_EQ(i4.data<std::int32_t>()[i], i - 7);
  const NpyArray i8 = read_npy(path("i8.npy"));
  for (int i = 0; i < 24; ++i) EXPECT_EQ(i8.data<std::int64_t>()[i], i * 100000000000LL);
  const NpyArray u1 = read_npy(path("u1.npy"));
  for (int i = 0; i < 24; ++i) EXPECT_EQ(u1.data<std::uint8_t>()[i], i * 9 % 256);
  const NpyArray scalar = read_npy(path("scalar.npy"));
  EXPECT_TRUE(scalar.shape.empty());
  EXPECT_EQ(scalar.data<float>()[0], 2.5f);
  EXPECT_EQ(read_npy(path("empty.npy")).shape, (std::vector<std::int64_t>{0, 3}));
  expect_input_error([&] { read_npy(path("fortran.npy")); }, "fortran.npy", "Fortran");
  expect_input_error([&] { read_npy(path("big.npy")); }, "big.npy", "big-endian");
}

TEST_F(Npy, NumpyReadsOurFiles) {
  if (!python_has_numpy()) GTEST_SKIP() << "/usr/bin/python3 with numpy not found; skipping";
  const std::vector<float> f = iota_values<float>(2 * 3 * 4, 0.5);
  write_npy(path("f4.npy"), make_npy_array<float>({2, 3, 4}, f.data()));
  const std::vector<std::int64_t> i = iota_values<std::int64_t>(5, -3);
  write_npy(path("i8.npy"), make_npy_array<std::int64_t>({5}, i.data()));
  const std::vector<std::uint8_t> u = {7};
  write_npy(path("u1.npy"), make_npy_array<std::uint8_t>({}, u.data()));
  ShapeStack s(3, 2);
  for (std::size_t k = 0; k < s.data.size(); ++k) s.data[k] = static_cast<float>(k) - 1.5f;
  write_npy_shape_stack(path("stack.npy"), s);
  EXPECT_EQ(python("import numpy as np; "
                   "a = np.load('f4.npy'); "
                   "assert a.dtype == np.float32 and a.shape == (2, 3, 4), a; "
                   "assert (a == np.arange(24).reshape(2, 3, 4) * 0.5).all(); "
                   "b = np.load('i8.npy'); "
                   "assert b.dtype == np.int64 and (b == np.arange(5) * -3).all(), b; "
                   "c = np.load('u1.npy'); "
                   "assert c.shape == () and c.dtype == np.uint8 and c == 7, c; "
                   "d = np.load('stack.npy'); "
                   "assert d.shape == (3, 2, 3) and (d.ravel() == np.arange(18) - 1.5).all()"),
            0);
}

}  // namespace
}  // namespace arapd::geometry
