#include "geometry/io/ply_header.h"

#include <algorithm>
#include <cstdint>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include "geometry/core/error.h"

namespace arapd::geometry::detail {
namespace {

bool is_ply_type(const std::string& t) {
  static const std::set<std::string> kTypes = {
      "char", "uchar", "short", "ushort", "int",   "uint",   "float",   "double",
      "int8", "uint8", "int16", "uint16", "int32", "uint32", "float32", "float64"};
  return kTypes.count(t) > 0;
}

}  // namespace

std::string checked_ply_bytes(const std::string& what, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::string line, header;
  const std::string where = what + ": '" + path + "' line ";
  bool format_seen = false, element_seen = false;
  std::uintmax_t items = 0;  // declared items of all elements
  for (long lineno = 1; std::getline(in, line); ++lineno) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    std::istringstream words(line);
    std::string keyword, extra;
    words >> keyword;
    const std::string at = where + std::to_string(lineno) + ": ";
    if (lineno == 1) {
      if (keyword != "ply") throw InputError(at + "expected 'ply', the PLY magic");
      header += "ply\n";
      continue;
    }
    if (keyword == "comment" || keyword == "obj_info") continue;  // dropped: see the header
    header += line + "\n";
    if (!format_seen || keyword == "format") {
      std::string format, version;
      if (keyword != "format" || format_seen || !(words >> format >> version) ||
          (format != "ascii" && format != "binary_little_endian" &&
           format != "binary_big_endian") ||
          version != "1.0" || (words >> extra))
        throw InputError(at +
                         "expected 'format ascii|binary_little_endian|binary_big_endian "
                         "1.0' once, after 'ply', got '" +
                         line + "'");
      format_seen = true;
      continue;
    }
    if (keyword == "end_header") {
      if (words >> extra) throw InputError(at + "text after end_header: '" + line + "'");
      if (!element_seen) throw InputError(at + "the header declares no element");
      std::ostringstream body(std::ios::binary);
      body << in.rdbuf();
      const std::string data = body.str();
      // Every item takes at least one byte, so the data bounds the counts (OpenMesh otherwise
      // reports each missing item of a count of 10^17, for ever).
      if (items > data.size())
        throw InputError(what + ": '" + path + "' declares " + std::to_string(items) +
                         " element items, more than its " + std::to_string(data.size()) +
                         " bytes of data can hold; truncated or corrupt header?");
      header += data;
      return header;
    }
    if (keyword == "element") {
      std::string name;
      long count = -1;
      if (!(words >> name >> count) || count < 0 || (words >> extra))
        throw InputError(at + "expected 'element <name> <count>', got '" + line + "'");
      element_seen = true;
      items = std::min<std::uintmax_t>(items + static_cast<std::uintmax_t>(count),
                                       std::numeric_limits<std::uintmax_t>::max() / 2);
      continue;
    }
    if (keyword == "property") {
      if (!element_seen) throw InputError(at + "a property before any element");
      std::string type, count_type, item_type, name;
      bool ok = static_cast<bool>(words >> type);
      if (ok && type == "list")
        ok = (words >> count_type >> item_type >> name) && is_ply_type(count_type) &&
             is_ply_type(item_type);
      else
        ok = ok && (words >> name) && is_ply_type(type);
      if (!ok || (words >> extra))
        throw InputError(at +
                         "expected 'property <type> <name>' or 'property list <type> "
                         "<type> <name>', got '" +
                         line + "'");
      continue;
    }
    throw InputError(at + "'" + keyword +
                     "' is not a PLY header keyword (expected format, comment, obj_info, "
                     "element, property or end_header)");
  }
  throw InputError(what + ": '" + path + "': the PLY header has no end_header line");
}

}  // namespace arapd::geometry::detail
