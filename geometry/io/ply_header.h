#pragma once
// Internal to arapd_geometry: a check of a PLY header before OpenMesh parses it. OpenMesh's PLY
// reader loops forever on some malformed headers (a line of an unknown keyword whose last word
// is "element", found by the read_mesh fuzzer, scripts/fuzz.sh), so the header is checked and every
// line must start with a keyword of the PLY format, in the order the format prescribes (a property
// before any element made OpenMesh read out of bounds).

#include <string>

namespace arapd::geometry::detail {

// The bytes of the PLY file `path` for OpenMesh to read from a stream: the header checked, and
// its comment and obj_info lines dropped (OpenMesh also looped forever on a comment line ending
// in "element"). Throws InputError("<what>: '<path>' line N: ...") unless the file starts with
// "ply", then one format line, then element lines (name and count) each followed by its
// property lines (known types), up to "end_header".
std::string checked_ply_bytes(const std::string& what, const std::string& path);

}  // namespace arapd::geometry::detail
