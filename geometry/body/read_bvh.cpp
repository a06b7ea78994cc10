#include "geometry/body/read_bvh.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <unordered_map>
#include <utility>

#include "geometry/core/error.h"
#include "geometry/core/file_util.h"

namespace arapd::geometry {
namespace {

constexpr double kDegree = M_PI / 180.0;

// One BVH channel: a position or rotation about one of the joint's axes.
struct Channel {
  bool rotation = false;
  int axis = 0;  // 0 = X, 1 = Y, 2 = Z
};

bool is_space(char c) {
  return c == ' ' || c == '\t' || c == '\v' || c == '\f';
}

// A cursor over the lines of a BVH file with line-numbered errors. Braces are tokens of their
// own, so "ROOT Hips {" and "{OFFSET" both read as expected.
class BvhParser {
 public:
  BvhParser(std::string path, std::vector<std::string> lines)
      : path_(std::move(path)), lines_(std::move(lines)) {}

  BvhMotion parse() {
    BvhMotion motion;
    parse_hierarchy(motion);
    parse_motion(motion);
    return motion;
  }

 private:
  [[noreturn]] void fail(long lineno, const std::string& message) const {
    throw InputError("read_bvh: '" + path_ + "' line " + std::to_string(lineno) + ": " + message);
  }
  long last_lineno() const { return static_cast<long>(lines_.size()); }

  // Next token (a brace, or a run of non-space non-brace characters); false at the end of file.
  bool next_token(std::string& token, long& at) {
    while (line_ < lines_.size()) {
      const std::string& line = lines_[line_];
      while (pos_ < line.size() && is_space(line[pos_])) ++pos_;
      if (pos_ == line.size()) {
        ++line_;
        pos_ = 0;
        continue;
      }
      at = static_cast<long>(line_) + 1;
      const std::size_t begin = pos_;
      if (line[pos_] == '{' || line[pos_] == '}') {
        ++pos_;
      } else {
        while (pos_ < line.size() && !is_space(line[pos_]) && line[pos_] != '{' &&
               line[pos_] != '}') {
          ++pos_;
        }
      }
      token = line.substr(begin, pos_ - begin);
      return true;
    }
    return false;
  }

  std::string expect_token(const std::string& what) {
    std::string token;
    long at = 0;
    if (!next_token(token, at)) fail(last_lineno(), "file ends (truncated), expected " + what);
    last_at_ = at;
    return token;
  }

  // The rest of the current line up to an opening brace (left for next_token), trimmed: joint
  // names may contain spaces.
  std::string rest_of_line_until_brace() {
    if (line_ >= lines_.size()) return {};
    const std::string& line = lines_[line_];
    std::size_t end = line.find('{', pos_);
    const bool brace = end != std::string::npos;
    if (!brace) end = line.size();
    std::size_t b = pos_, e = end;
    while (b < e && is_space(line[b])) ++b;
    while (e > b && is_space(line[e - 1])) --e;
    std::string text = line.substr(b, e - b);
    if (brace) {
      pos_ = end;
    } else {
      ++line_;
      pos_ = 0;
    }
    return text;
  }

  double number(const std::string& token, long at, const std::string& what) const {
    errno = 0;
    char* end = nullptr;
    const double v = std::strtod(token.c_str(), &end);
    if (end == token.c_str() || *end != '\0') {
      fail(at, what + " '" + token + "' is not a number");
    }
    if (!std::isfinite(v)) fail(at, what + " is '" + token + "', expected a finite number");
    return v;
  }

  long integer(const std::string& token, long at, const std::string& what) const {
    errno = 0;
    char* end = nullptr;
    const long v = std::strtol(token.c_str(), &end, 10);
    if (end == token.c_str() || *end != '\0' || errno == ERANGE) {
      fail(at, what + " '" + token + "' is not an integer");
    }
    return v;
  }

  void expect_brace(const std::string& what) {
    const std::string token = expect_token("'{' opening " + what);
    if (token != "{") fail(last_at_, "found '" + token + "', expected '{' opening " + what);
  }

  // An open ROOT/JOINT (joint >= 0) or End Site (end_site >= 0) block.
  struct Block {
    Index joint = -1;
    Index end_site = -1;
    long line = 0;
    bool has_offset = false;
    bool has_channels = false;
  };

  std::string block_name(const BvhMotion& motion, const Block& block) const {
    if (block.joint >= 0) return "joint '" + motion.skeleton.joints[block.joint].name + "'";
    const Index parent = motion.end_sites[block.end_site].parent;
    return "the End Site of '" + motion.skeleton.joints[parent].name + "'";
  }

  void parse_hierarchy(BvhMotion& motion) {
    std::string token;
    long at = 0;
    if (!next_token(token, at)) fail(last_lineno(), "file has no content, expected HIERARCHY");
    if (token != "HIERARCHY") fail(at, "found '" + token + "', expected HIERARCHY");
    std::vector<Block> stack;
    std::unordered_map<std::string, long> name_line;
    bool root_done = false;
    while (true) {
      if (!next_token(token, at)) {
        if (!stack.empty()) {
          fail(last_lineno(), "file ends inside " + block_name(motion, stack.back()) +
                                  " (opened on line " + std::to_string(stack.back().line) +
                                  "), expected '}' (truncated file)");
        }
        if (!root_done) fail(last_lineno(), "HIERARCHY has no ROOT");
        fail(last_lineno(), "file ends after the HIERARCHY, expected MOTION");
      }
      if (token == "ROOT" || token == "JOINT") {
        if (token == "ROOT" && !stack.empty()) fail(at, "ROOT inside another joint");
        if (token == "ROOT" && root_done) {
          fail(at, "a second ROOT; only one hierarchy per file is supported");
        }
        if (token == "JOINT" && (stack.empty() || stack.back().joint < 0)) {
          fail(at, "JOINT outside a ROOT or inside an End Site");
        }
        const std::string name = rest_of_line_until_brace();
        if (name.empty()) fail(at, token + " without a name");
        const auto [it, inserted] = name_line.emplace(name, at);
        if (!inserted) {
          fail(at, "joint name '" + name + "' is used again (first on line " +
                       std::to_string(it->second) + "), expected unique names");
        }
        Joint joint;
        joint.name = name;
        joint.parent = stack.empty() ? -1 : stack.back().joint;
        motion.skeleton.joints.push_back(joint);
        channels_.emplace_back();
        expect_brace("joint '" + name + "'");
        Block block;
        block.joint = motion.skeleton.num_joints() - 1;
        block.line = at;
        stack.push_back(block);
      } else if (token == "End") {
        const std::string site = rest_of_line_until_brace();
        if (site != "Site") fail(at, "found 'End " + site + "', expected 'End Site'");
        if (stack.empty() || stack.back().joint < 0) fail(at, "End Site outside a joint");
        motion.end_sites.push_back({stack.back().joint, Eigen::Vector3d::Zero()});
        expect_brace("an End Site");
        Block block;
        block.end_site = static_cast<Index>(motion.end_sites.size()) - 1;
        block.line = at;
        stack.push_back(block);
      } else if (token == "OFFSET") {
        if (stack.empty()) fail(at, "OFFSET outside a joint");
        Block& block = stack.back();
        if (block.has_offset) fail(at, "a second OFFSET in " + block_name(motion, block));
        Eigen::Vector3d offset;
        for (int k = 0; k < 3; ++k) {
          const std::string value = expect_token("three OFFSET values");
          offset[k] = number(value, last_at_, "OFFSET value");
        }
        if (block.joint >= 0) {
          motion.skeleton.joints[block.joint].offset = offset;
        } else {
          motion.end_sites[block.end_site].offset = offset;
        }
        block.has_offset = true;
      } else if (token == "CHANNELS") {
        if (stack.empty() || stack.back().joint < 0) fail(at, "CHANNELS outside a joint");
        Block& block = stack.back();
        if (block.has_channels) fail(at, "a second CHANNELS in " + block_name(motion, block));
        const std::string count = expect_token("the number of channels");
        const long n = integer(count, last_at_, "CHANNELS count");
        if (n < 0 || n > 6) {
          fail(at, "CHANNELS count is " + std::to_string(n) + ", expected 0 to 6");
        }
        std::vector<Channel>& channels = channels_[static_cast<std::size_t>(block.joint)];
        bool seen[2][3] = {{false, false, false}, {false, false, false}};
        for (long c = 0; c < n; ++c) {
          const std::string name = expect_token(std::to_string(n) + " channel names");
          const bool known =
              name.size() == 9 && (name[0] == 'X' || name[0] == 'Y' || name[0] == 'Z') &&
              (name.compare(1, 8, "position") == 0 || name.compare(1, 8, "rotation") == 0);
          if (!known) {
            fail(last_at_, "unknown channel '" + name + "' (CHANNELS says " + std::to_string(n) +
                               " names), expected one of Xposition Yposition Zposition " +
                               "Xrotation Yrotation Zrotation");
          }
          Channel channel;
          channel.axis = name[0] - 'X';
          channel.rotation = name[1] == 'r';
          if (seen[channel.rotation][channel.axis]) {
            fail(last_at_, "channel '" + name + "' is listed twice");
          }
          seen[channel.rotation][channel.axis] = true;
          channels.push_back(channel);
        }
        block.has_channels = true;
      } else if (token == "}") {
        if (stack.empty()) fail(at, "'}' without an open joint");
        if (!stack.back().has_offset) fail(at, block_name(motion, stack.back()) + " has no OFFSET");
        stack.pop_back();
        if (stack.empty()) root_done = true;
      } else if (token == "MOTION") {
        if (!stack.empty()) {
          fail(at, "MOTION inside " + block_name(motion, stack.back()) + " (opened on line " +
                       std::to_string(stack.back().line) + "), expected '}' first");
        }
        if (!root_done) fail(at, "MOTION before any ROOT");
        return;
      } else {
        fail(at, "unexpected '" + token + "'" +
                     (stack.empty() ? ", expected ROOT or MOTION"
                                    : ", expected JOINT, End Site, OFFSET, CHANNELS or '}'"));
      }
    }
  }

  // Reads a "Frames:" / "Frame Time:" line however the whitespace falls ("Frames:",
  // "Frames :", "Frames:12") and returns its value; the cursor moves to the next line.
  std::string labelled_value(const std::string& label, const std::string& shown) {
    while (line_ < lines_.size()) {
      const std::string& line = lines_[line_];
      std::string joined;
      for (std::size_t p = pos_; p < line.size(); ++p) {
        if (!is_space(line[p])) joined += line[p];
      }
      last_at_ = static_cast<long>(line_) + 1;
      ++line_;
      pos_ = 0;
      if (joined.empty()) continue;
      if (joined.compare(0, label.size(), label) != 0) {
        fail(last_at_, "found '" + joined + "', expected '" + shown + " <value>'");
      }
      if (joined.size() == label.size()) fail(last_at_, "'" + shown + "' without a value");
      return joined.substr(label.size());
    }
    fail(last_lineno(), "file ends (truncated), expected '" + shown + " <value>'");
  }

  void parse_motion(BvhMotion& motion) {
    // Each value is parsed after labelled_value has set last_at_ to its line.
    const std::string frames_text = labelled_value("Frames:", "Frames:");
    const long frames = integer(frames_text, last_at_, "Frames:");
    const long frames_line = last_at_;
    if (frames <= 0) {
      fail(frames_line, "Frames: " + std::to_string(frames) +
                            ", a BVH without frames; expected at least one frame");
    }
    const std::string time_text = labelled_value("FrameTime:", "Frame Time:");
    motion.frame_time = number(time_text, last_at_, "Frame Time:");
    if (motion.frame_time <= 0.0) {
      fail(last_at_, "Frame Time: is " + std::to_string(motion.frame_time) + ", expected > 0");
    }
    const std::size_t first_frame_line = line_;  // 0-based

    // Column of each channel in a frame line: joints in file order, channels as listed.
    const Index J = motion.skeleton.num_joints();
    std::size_t num_values = 0;
    bool nonroot_positions = false;
    for (Index j = 0; j < J; ++j) {
      for (const Channel& c : channels_[static_cast<std::size_t>(j)]) {
        if (!c.rotation && j > 0) nonroot_positions = true;
        ++num_values;
      }
    }

    // Bounded by the line count, so a huge "Frames:" in a short file fails cleanly below.
    motion.frames.reserve(std::min(static_cast<std::size_t>(frames), lines_.size()));
    std::vector<double> values;
    values.reserve(num_values);
    long frame_lines = 0;
    for (std::size_t l = first_frame_line; l < lines_.size() && num_values > 0; ++l) {
      const std::string& line = lines_[l];
      const long at = static_cast<long>(l) + 1;
      std::size_t p = 0;
      while (p < line.size() && is_space(line[p])) ++p;
      if (p == line.size()) continue;  // blank lines, e.g. at the end of the file
      // Lines after the declared frames are ignored, as assimp does: some exporters write one
      // more frame than they count (Boxing_Toes.bvh of assimp-testmodels).
      if (frame_lines == frames) break;
      values.clear();
      const char* s = line.c_str();
      const char* const end = s + line.size();
      while (true) {
        while (s < end && is_space(*s)) ++s;
        if (s == end) break;
        const char* word_end = s;
        while (word_end < end && !is_space(*word_end)) ++word_end;
        char* parsed = nullptr;
        const double v = std::strtod(s, &parsed);
        if (parsed != word_end) {
          fail(at, "frame value '" + std::string(s, word_end) + "' is not a number");
        }
        if (!std::isfinite(v)) {
          fail(at, "frame value '" + std::string(s, word_end) + "' is not a finite number");
        }
        values.push_back(v);
        s = word_end;
      }
      if (values.size() != num_values) {
        fail(at, "frame " + std::to_string(frame_lines + 1) + " has " +
                     std::to_string(values.size()) + " values, expected " +
                     std::to_string(num_values) + " (one per channel)");
      }
      motion.frames.push_back(make_pose(motion.skeleton, values, nonroot_positions));
      ++frame_lines;
    }
    if (num_values == 0) {
      // No channels at all: every frame is the rest pose and frame lines are empty.
      motion.frames.assign(static_cast<std::size_t>(frames), Pose::rest(J));
      return;
    }
    if (frame_lines < frames) {
      fail(last_lineno(), "file ends after " + std::to_string(frame_lines) +
                              " frame lines but 'Frames: " + std::to_string(frames) + "' (line " +
                              std::to_string(frames_line) + ") says more (truncated file)");
    }
  }

  Pose make_pose(const Skeleton& skeleton, const std::vector<double>& values,
                 bool nonroot_positions) const {
    const Index J = skeleton.num_joints();
    Pose pose = Pose::rest(J);
    if (nonroot_positions) pose.joint_translations.setZero(J, 3);
    std::size_t column = 0;
    for (Index j = 0; j < J; ++j) {
      const Eigen::Vector3d& offset = skeleton.joints[j].offset;
      Eigen::Vector3d t = offset;
      Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
      bool rotated = false;
      for (const Channel& c : channels_[static_cast<std::size_t>(j)]) {
        const double v = values[column++];
        if (c.rotation) {
          R = R * Eigen::AngleAxisd(v * kDegree, Eigen::Vector3d::Unit(c.axis)).toRotationMatrix();
          rotated = true;
        } else {
          t[c.axis] = v;  // position channels replace the offset component
        }
      }
      if (rotated) pose.rotations.row(j) = axis_angle_from_rotation(R).transpose();
      if (j == 0) {
        pose.root_translation = t - offset;
      } else if (nonroot_positions) {
        pose.joint_translations.row(j) = (t - offset).transpose();
      }
    }
    return pose;
  }

  std::string path_;
  std::vector<std::string> lines_;
  std::size_t line_ = 0;  // cursor: line index and position in it
  std::size_t pos_ = 0;
  long last_at_ = 0;                            // line of the last expect_token
  std::vector<std::vector<Channel>> channels_;  // per joint, as listed
};

}  // namespace

BvhMotion read_bvh(const std::string& path) {
  detail::require_nonempty_file("read_bvh", path);
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError("read_bvh: cannot open '" + path + "'");
  std::ostringstream buffer;
  buffer << in.rdbuf();
  const std::string text = buffer.str();
  // Lines split at LF, CRLF or a lone CR.
  std::vector<std::string> lines;
  std::string current;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '\n' || c == '\r') {
      lines.push_back(std::move(current));
      current.clear();
      if (c == '\r' && i + 1 < text.size() && text[i + 1] == '\n') ++i;
    } else {
      current += c;
    }
  }
  if (!current.empty() || lines.empty()) lines.push_back(std::move(current));
  BvhMotion motion = BvhParser(path, std::move(lines)).parse();
  motion.skeleton.check();  // the parser already guarantees it; a cheap safety net
  return motion;
}

MatrixX3d end_site_positions(const std::vector<BvhEndSite>& end_sites,
                             const std::vector<Eigen::Isometry3d>& G) {
  MatrixX3d X(static_cast<Eigen::Index>(end_sites.size()), 3);
  for (std::size_t e = 0; e < end_sites.size(); ++e) {
    const Index p = end_sites[e].parent;
    if (p < 0 || static_cast<std::size_t>(p) >= G.size()) {
      throw InputError("end_site_positions: end site " + std::to_string(e) + " hangs from joint " +
                       std::to_string(p) + ", expected a joint in [0, " + std::to_string(G.size()) +
                       ")");
    }
    X.row(static_cast<Eigen::Index>(e)) =
        (G[static_cast<std::size_t>(p)] * end_sites[e].offset).transpose();
  }
  return X;
}

BvhMotion end_sites_as_joints(const BvhMotion& motion) {
  BvhMotion out = motion;
  out.end_sites.clear();
  Skeleton& skeleton = out.skeleton;
  const Index J = skeleton.num_joints();
  for (const BvhEndSite& site : motion.end_sites) {
    if (site.parent < 0 || site.parent >= J) {
      throw InputError("end_sites_as_joints: an end site hangs from joint " +
                       std::to_string(site.parent) + ", expected a joint in [0, " +
                       std::to_string(J) + ")");
    }
    const std::string base = skeleton.joints[site.parent].name + "_end";
    std::string name = base;
    for (int k = 2; skeleton.find(name) >= 0; ++k) name = base + "_" + std::to_string(k);
    skeleton.joints.push_back({name, site.parent, site.offset});
  }
  const Index added = skeleton.num_joints() - J;
  for (Pose& pose : out.frames) {
    pose.rotations.conservativeResize(J + added, 3);
    pose.rotations.bottomRows(added).setZero();
    if (pose.joint_translations.rows() != 0) {
      pose.joint_translations.conservativeResize(J + added, 3);
      pose.joint_translations.bottomRows(added).setZero();
    }
  }
  return out;
}

double rest_height(const BvhMotion& motion, int up_axis) {
  if (up_axis < 0 || up_axis > 2) {
    throw std::invalid_argument("rest_height: up_axis is " + std::to_string(up_axis) +
                                ", expected 0, 1 or 2");
  }
  const Skeleton& skeleton = motion.skeleton;
  const MatrixX3d joints = rest_joint_positions(skeleton);
  const MatrixX3d sites = end_site_positions(
      motion.end_sites, forward_kinematics(skeleton, Pose::rest(skeleton.num_joints())));
  double lo = joints.col(up_axis).minCoeff(), hi = joints.col(up_axis).maxCoeff();
  if (sites.rows() > 0) {
    lo = std::min(lo, sites.col(up_axis).minCoeff());
    hi = std::max(hi, sites.col(up_axis).maxCoeff());
  }
  return hi - lo;
}

}  // namespace arapd::geometry
