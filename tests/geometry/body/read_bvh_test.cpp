// Tests of geometry/read_bvh: hand-written files whose joint positions were worked out by hand
// (channel orders ZXY and XYZ, position channels in any slot), whitespace and CRLF tolerance,
// every kind of bad input (the error names the file and line), and the CMU clips of
// assimp-testmodels where installed.
#include "geometry/body/read_bvh.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "geometry/core/error.h"

namespace arapd::geometry {
namespace {

namespace fs = std::filesystem;

// tests/data/bvh, from tests/geometry/body/read_bvh_test.cpp.
const fs::path kDataDir =
    fs::path(__FILE__).parent_path().parent_path().parent_path() / "data" / "bvh";
const fs::path kAssimpBvhDir = "/usr/share/assimp/models/BVH";

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string replace_all(std::string text, const std::string& from, const std::string& to) {
  for (std::size_t p = text.find(from); p != std::string::npos;
       p = text.find(from, p + to.size())) {
    text.replace(p, from.size(), to);
  }
  return text;
}

std::string replace_once(std::string text, const std::string& from, const std::string& to) {
  const std::size_t p = text.find(from);
  EXPECT_NE(p, std::string::npos) << "test setup: '" << from << "' not in the text";
  if (p != std::string::npos) text.replace(p, from.size(), to);
  return text;
}

// World positions of the joints (rows in joint order) followed by the end sites.
MatrixX3d positions(const BvhMotion& motion, std::size_t frame) {
  const auto G = forward_kinematics(motion.skeleton, motion.frames.at(frame));
  const MatrixX3d sites = end_site_positions(motion.end_sites, G);
  MatrixX3d X(static_cast<Eigen::Index>(G.size()) + sites.rows(), 3);
  for (std::size_t j = 0; j < G.size(); ++j) {
    X.row(static_cast<Eigen::Index>(j)) = G[j].translation().transpose();
  }
  X.bottomRows(sites.rows()) = sites;
  return X;
}

class ReadBvh : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::path(::testing::TempDir()) /
           ("arapd_read_bvh_" + std::to_string(::testing::UnitTest::GetInstance()->random_seed()) +
            "_" + ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  std::string write(const std::string& name, const std::string& text) const {
    const std::string path = (dir_ / name).string();
    std::ofstream(path, std::ios::binary) << text;
    return path;
  }
  // read_bvh throws InputError whose message names the file and contains every fragment.
  void expect_rejected(const std::string& name, const std::string& text,
                       const std::vector<std::string>& fragments) const {
    const std::string path = write(name, text);
    try {
      read_bvh(path);
      ADD_FAILURE() << "read_bvh accepted " << name;
    } catch (const InputError& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      for (const std::string& f : fragments) {
        EXPECT_NE(what.find(f), std::string::npos) << name << ": '" << f << "' not in: " << what;
      }
    }
  }

  fs::path dir_;
};

TEST_F(ReadBvh, ThreeJointsMatchPositionsWorkedOutByHand) {
  const BvhMotion m = read_bvh((kDataDir / "three_joints.bvh").string());
  ASSERT_EQ(m.skeleton.num_joints(), 3);
  EXPECT_EQ(m.skeleton.joints[0].name, "hips");
  EXPECT_EQ(m.skeleton.joints[1].name, "spine");
  EXPECT_EQ(m.skeleton.joints[2].name, "head");
  EXPECT_EQ(m.skeleton.joints[2].parent, 1);
  EXPECT_EQ(m.skeleton.joints[1].offset, Eigen::Vector3d(0, 2, 0));
  ASSERT_EQ(m.end_sites.size(), 1u);
  EXPECT_EQ(m.end_sites[0].parent, 2);
  EXPECT_EQ(m.end_sites[0].offset, Eigen::Vector3d(0, 0.5, 0));
  ASSERT_EQ(m.frames.size(), 4u);
  EXPECT_DOUBLE_EQ(m.frame_time, 0.04);
  EXPECT_EQ(m.units, "as in file");
  EXPECT_DOUBLE_EQ(rest_height(m), 3.5);
  EXPECT_EQ(m.frames[0].joint_translations.rows(), 0);  // only the root has positions

  // Rows: hips, spine, head, head's end site. Rotations by 90 degrees: Rz: y -> -x,
  // Rx: y -> z, z -> -y, Ry: x -> -z.
  MatrixX3d expected[4];
  // Frame 1: root moved to (1, 2, 3), no rotation.
  expected[0].resize(4, 3);
  expected[0] << 1, 2, 3, 1, 4, 3, 1, 5, 3, 1, 5.5, 3;
  // Frame 2: root Zrotation 90 lays the chain along -x.
  expected[1].resize(4, 3);
  expected[1] << 0, 0, 0, -2, 0, 0, -3, 0, 0, -3.5, 0, 0;
  // Frame 3: root ZXY (z 90, x 90) = Rz Rx puts the spine offset (0, 2, 0) at (0, 0, 2) (the
  // other order, Rx Rz, would give (-2, 0, 0)); spine XYZ (x 90, z 90) = Rx Rz turns (0, 1, 0)
  // into (-1, 0, 0), which the root maps to (0, -1, 0); head ZXY (z 90, y 90) = Rz Ry turns the
  // end site (0, 0.5, 0) into (-0.5, 0, 0), then spine and root take it to (-0.5, 0, 0).
  expected[2].resize(4, 3);
  expected[2] << 0, 0, 0, 0, 0, 2, 0, -1, 2, -0.5, -1, 2;
  // Frame 4: head Xrotation 90 tilts the end site from +y to +z.
  expected[3].resize(4, 3);
  expected[3] << 0, 0, 0, 0, 2, 0, 0, 3, 0, 0, 3, 0.5;
  for (std::size_t f = 0; f < 4; ++f) {
    EXPECT_LT((positions(m, f) - expected[f]).cwiseAbs().maxCoeff(), 1e-12)
        << "frame " << f + 1 << ":\n"
        << positions(m, f);
  }
  // Frame 2's root rotation as axis-angle: 90 degrees about +z.
  EXPECT_LT((m.frames[1].rotations.row(0).transpose() - Eigen::Vector3d(0, 0, M_PI / 2)).norm(),
            1e-12);
}

TEST_F(ReadBvh, PositionChannelsInAnySlotReplaceTheOffset) {
  const BvhMotion m = read_bvh((kDataDir / "channel_layouts.bvh").string());
  ASSERT_EQ(m.skeleton.num_joints(), 4);
  EXPECT_EQ(m.skeleton.find("Left Thigh"), 1);  // names may contain spaces
  EXPECT_EQ(m.skeleton.find("TailTip"), 3);     // a joint without CHANNELS
  ASSERT_EQ(m.end_sites.size(), 1u);
  ASSERT_EQ(m.frames.size(), 2u);
  EXPECT_DOUBLE_EQ(m.frame_time, 0.5);

  // Frame 1: the root's position channels repeat its OFFSET (10, 20, 30): no translation.
  // Tail's position channels are all 0, so Tail sits on the root instead of 1 behind it.
  EXPECT_LT(m.frames[0].root_translation.norm(), 1e-15);
  ASSERT_EQ(m.frames[0].joint_translations.rows(), 4);
  EXPECT_EQ(m.frames[0].joint_translations.row(2), Eigen::RowVector3d(0, 0, 1));
  MatrixX3d expected0(5, 3);  // Pelvis, Left Thigh, Tail, TailTip, thigh end site
  expected0 << 10, 20, 30, 11, 20, 30, 10, 20, 30, 10, 20, 29, 11, 18, 30;
  EXPECT_LT((positions(m, 0) - expected0).cwiseAbs().maxCoeff(), 1e-12) << positions(m, 0);

  // Frame 2: root at (Xposition 7, Yposition 5, z from OFFSET 30), Yrotation 90 (x -> -z,
  // z -> x). Thigh Zrotation 90 turns its end site (0, -2, 0) into (2, 0, 0), then (0, 0, -2).
  // Tail's local translation (1, 2, -3) becomes (-3, 2, -1); TailTip (0, 0, -1) becomes
  // (-1, 0, 0).
  MatrixX3d expected1(5, 3);
  expected1 << 7, 5, 30, 7, 5, 29, 4, 7, 29, 3, 7, 29, 7, 5, 27;
  EXPECT_LT((positions(m, 1) - expected1).cwiseAbs().maxCoeff(), 1e-12) << positions(m, 1);
  EXPECT_LT((m.frames[1].root_translation - Eigen::Vector3d(-3, -15, 0)).norm(), 1e-12);
}

TEST_F(ReadBvh, ToleratesCrlfTabsAndBracesOnTheirLines) {
  const std::string text = read_text(kDataDir / "three_joints.bvh");
  const BvhMotion reference = read_bvh((kDataDir / "three_joints.bvh").string());
  std::string messy = replace_all(text, "\n", "\r\n");
  messy = replace_all(messy, "  ", "\t \t");
  messy = replace_once(messy, "ROOT hips\r\n{", "ROOT hips{");
  messy = replace_once(messy, "End Site\r\n", "End  Site ");
  messy = replace_once(messy, "Frames: 4", "Frames:4");
  messy = replace_once(messy, "Frame Time: 0.04", "Frame   Time : 0.04\r\n\r\n");
  messy += "\r\n\r\n";
  for (const std::string& variant : {messy, replace_all(text, "\n", "\r")}) {
    const BvhMotion m = read_bvh(write("messy.bvh", variant));
    ASSERT_EQ(m.skeleton.num_joints(), 3);
    EXPECT_EQ(m.skeleton.joints[0].name, "hips");
    ASSERT_EQ(m.frames.size(), reference.frames.size());
    for (std::size_t f = 0; f < m.frames.size(); ++f) {
      EXPECT_EQ(positions(m, f), positions(reference, f));
    }
  }
}

TEST_F(ReadBvh, RejectsBadInputNamingFileAndLine) {
  const std::string good = read_text(kDataDir / "three_joints.bvh");
  const std::string hierarchy = good.substr(0, good.find("MOTION"));
  expect_rejected("missing.bvh", "", {"empty"});
  fs::remove(dir_ / "missing.bvh");
  try {
    read_bvh((dir_ / "missing.bvh").string());
    ADD_FAILURE() << "read a missing file";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("does not exist"), std::string::npos) << e.what();
  }
  expect_rejected("empty.bvh", "", {"empty"});
  expect_rejected("blank.bvh", " \n\t\n", {"expected HIERARCHY"});
  expect_rejected("not_bvh.bvh", "ply\nformat ascii 1.0\n", {"line 1", "'ply'", "HIERARCHY"});
  expect_rejected("truncated_hierarchy.bvh", good.substr(0, good.find("JOINT head")),
                  {"truncated", "joint 'spine'", "opened on line 6"});
  expect_rejected("no_motion.bvh", hierarchy, {"expected MOTION"});
  expect_rejected("no_frames_line.bvh", hierarchy + "MOTION\n", {"Frames:"});
  expect_rejected("zero_frames.bvh", replace_once(good, "Frames: 4", "Frames: 0"),
                  {"line 22", "without frames"});
  expect_rejected("bad_frames.bvh", replace_once(good, "Frames: 4", "Frames: four"),
                  {"line 22", "not an integer"});
  expect_rejected("no_frame_time.bvh", replace_once(good, "Frame Time: 0.04\n", ""),
                  {"line 23", "Frame Time:"});
  expect_rejected("zero_frame_time.bvh", replace_once(good, "Frame Time: 0.04", "Frame Time: 0"),
                  {"line 23", "> 0"});
  expect_rejected("short_frame.bvh", replace_once(good, "90 0 0  0 0 0  0 0 0", "90 0 0  0 0 0"),
                  {"line 25", "frame 2 has 9 values, expected 12"});
  expect_rejected("long_frame.bvh", replace_once(good, "0 90 0\n", "0 90 0 1\n"),
                  {"line 27", "13 values, expected 12"});
  expect_rejected("few_frames.bvh", replace_once(good, "Frames: 4", "Frames: 5"),
                  {"truncated", "4 frame lines"});
  expect_rejected("word_in_frame.bvh", replace_once(good, "1 2 3", "1 two 3"),
                  {"line 24", "'two' is not a number"});
  expect_rejected("nan_in_frame.bvh", replace_once(good, "1 2 3", "1 nan 3"),
                  {"line 24", "not a finite number"});
  expect_rejected("inf_in_frame.bvh", replace_once(good, "1 2 3", "1 2 -inf"),
                  {"line 24", "not a finite number"});
  expect_rejected("nan_offset.bvh", replace_once(good, "OFFSET 0 2 0", "OFFSET 0 NaN 0"),
                  {"line 8", "finite"});
  expect_rejected("short_offset.bvh", replace_once(good, "OFFSET 0 2 0", "OFFSET 0 2"),
                  {"line 9", "'CHANNELS' is not a number"});
  expect_rejected(
      "unknown_channel.bvh",
      replace_once(good, "Xrotation Yrotation Zrotation", "Xrotation Wrotation Zrotation"),
      {"line 9", "unknown channel 'Wrotation'"});
  expect_rejected(
      "lower_case_channel.bvh",
      replace_once(good, "Xrotation Yrotation Zrotation", "xrotation Yrotation Zrotation"),
      {"line 9", "unknown channel 'xrotation'"});
  expect_rejected("channel_count.bvh",
                  replace_once(good, "CHANNELS 3 Xrotation", "CHANNELS 4 Xrotation"),
                  {"line 10", "unknown channel 'JOINT'", "CHANNELS says 4"});
  expect_rejected(
      "repeated_channel.bvh",
      replace_once(good, "Xrotation Yrotation Zrotation", "Xrotation Yrotation Xrotation"),
      {"line 9", "listed twice"});
  expect_rejected("duplicate_name.bvh", replace_once(good, "JOINT head", "JOINT spine"),
                  {"line 10", "'spine'", "first on line 6"});
  expect_rejected("two_roots.bvh", replace_once(good, "MOTION", hierarchy.substr(10) + "MOTION"),
                  {"line 21", "second ROOT"});
  expect_rejected("extra_brace.bvh", replace_once(good, "MOTION", "}\nMOTION"),
                  {"line 21", "'}' without an open joint"});
  expect_rejected("no_offset.bvh", replace_once(good, "    OFFSET 0 2 0\n", ""),
                  {"joint 'spine' has no OFFSET"});
  expect_rejected("end_site_typo.bvh", replace_once(good, "End Site", "End Sight"),
                  {"line 14", "'End Site'"});
}

TEST_F(ReadBvh, IgnoresLinesAfterTheDeclaredFrames) {
  // Exporters off by one (Boxing_Toes.bvh has 3070 frame lines for "Frames: 3069").
  const std::string good = read_text(kDataDir / "three_joints.bvh");
  const BvhMotion m = read_bvh(write("extra.bvh", replace_once(good, "Frames: 4", "Frames: 3")));
  ASSERT_EQ(m.frames.size(), 3u);
  const BvhMotion reference = read_bvh((kDataDir / "three_joints.bvh").string());
  for (std::size_t f = 0; f < 3; ++f) EXPECT_EQ(positions(m, f), positions(reference, f));
}

TEST_F(ReadBvh, EndSitesAsJointsKeepPositions) {
  const BvhMotion m = read_bvh((kDataDir / "channel_layouts.bvh").string());
  const BvhMotion leaves = end_sites_as_joints(m);
  ASSERT_EQ(leaves.skeleton.num_joints(), 5);
  EXPECT_TRUE(leaves.end_sites.empty());
  EXPECT_EQ(leaves.skeleton.joints[4].name, "Left Thigh_end");
  EXPECT_EQ(leaves.skeleton.joints[4].parent, 1);
  EXPECT_NO_THROW(leaves.skeleton.check());
  EXPECT_DOUBLE_EQ(rest_height(leaves), rest_height(m));
  for (std::size_t f = 0; f < m.frames.size(); ++f) {
    EXPECT_LT((positions(leaves, f) - positions(m, f)).cwiseAbs().maxCoeff(), 1e-12);
  }
  // A taken name gets a suffix.
  BvhMotion taken = m;
  taken.skeleton.joints[3].name = "Left Thigh_end";
  EXPECT_EQ(end_sites_as_joints(taken).skeleton.joints[4].name, "Left Thigh_end_2");
}

// The CMU motion capture of Debian's assimp-testmodels (scripts/install-deps.sh installs it).
TEST_F(ReadBvh, ReadsTheCmuClips) {
  if (!fs::is_directory(kAssimpBvhDir)) {
    GTEST_SKIP() << kAssimpBvhDir << " does not exist (install assimp-testmodels)";
  }
  for (const char* name : {"01_01.bvh", "01_03.bvh", "Boxing_Toes.bvh"}) {
    SCOPED_TRACE(name);
    const fs::path path = kAssimpBvhDir / name;
    ASSERT_TRUE(fs::exists(path));
    // Expected counts straight from the text, line by line.
    const std::string text = read_text(path);
    long num_joints = 0, num_end_sites = 0;
    std::size_t num_frames = 0;
    double frame_time = 0.0;
    {
      std::istringstream lines(text);
      std::string line;
      while (std::getline(lines, line)) {
        std::istringstream words(line);
        std::string first, second;
        words >> first >> second;
        if (first == "ROOT" || first == "JOINT") ++num_joints;
        if (first == "End" && second == "Site") ++num_end_sites;
        if (first == "Frames:") num_frames = std::stoul(second);
        if (first == "Frame" && second == "Time:") words >> frame_time;
      }
    }
    ASSERT_GT(num_frames, 0u);

    const BvhMotion m = read_bvh(path.string());
    EXPECT_EQ(m.skeleton.num_joints(), num_joints);
    EXPECT_EQ(static_cast<long>(m.end_sites.size()), num_end_sites);
    EXPECT_EQ(m.frames.size(), num_frames);
    EXPECT_DOUBLE_EQ(m.frame_time, frame_time);
    EXPECT_EQ(m.skeleton.joints[0].name, "Hips");
    const double height = rest_height(m);
    EXPECT_GT(height, 0.0);
    RecordProperty(std::string(name) + "_rest_height", std::to_string(height));

    // The root's channels start with Xposition Yposition Zposition and its OFFSET is 0, so the
    // first three numbers of a frame line are the root's world position.
    const std::size_t first =
        text.find_first_of("0123456789-.", text.find('\n', text.find("Frame Time")));
    std::istringstream frame0(text.substr(first, 200));
    Eigen::Vector3d root0;
    frame0 >> root0.x() >> root0.y() >> root0.z();
    EXPECT_LT((forward_kinematics(m.skeleton, m.frames[0])[0].translation() - root0).norm(), 1e-9);

    // Posed skeletons keep bone lengths: a rigid chain.
    for (std::size_t f = 0; f < m.frames.size(); f += 97) {
      const auto G = forward_kinematics(m.skeleton, m.frames[f]);
      for (Index j = 1; j < m.skeleton.num_joints(); ++j) {
        const Index p = m.skeleton.joints[j].parent;
        ASSERT_TRUE(G[j].matrix().allFinite());
        EXPECT_NEAR((G[j].translation() - G[p].translation()).norm(),
                    m.skeleton.joints[j].offset.norm(), 1e-9);
      }
    }
  }
}

}  // namespace
}  // namespace arapd::geometry
