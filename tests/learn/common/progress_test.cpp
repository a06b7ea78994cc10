// Tests of learn/progress: the terminal bar and the rate-limited plain lines (DESIGN.md
// section 6), with an injected clock so the interval is exact.
#include "learn/common/progress.h"

#include <gtest/gtest.h>

#include <sstream>
#include <string>

namespace arapd::learn {
namespace {

int count_lines(const std::string& s) {
  int n = 0;
  for (char c : s) n += c == '\n';
  return n;
}

TEST(FormatDuration, ReadsLikeAClock) {
  EXPECT_EQ(format_duration(0), "0s");
  EXPECT_EQ(format_duration(42.4), "42s");
  EXPECT_EQ(format_duration(65), "1m05s");
  EXPECT_EQ(format_duration(2 * 3600 + 3 * 60 + 10), "2h03m");
  EXPECT_EQ(format_duration(-1), "--");
}

TEST(Progress, TerminalRedrawsOneLineWithBarRateAndEta) {
  std::ostringstream out;
  {
    Progress p("stage I autoencoder", 10, 0, "shapes", out, /*terminal=*/true);
    p.update(1, 0.5, 200, 2.0);  // 100 shapes/s, 9 epochs left at 2 s each
    const std::string first = out.str();
    EXPECT_EQ(first.front(), '\r');
    EXPECT_NE(first.find("stage I autoencoder [##..................]"), std::string::npos) << first;
    EXPECT_NE(first.find("epoch 1/10"), std::string::npos) << first;
    EXPECT_NE(first.find("loss 0.5"), std::string::npos) << first;
    EXPECT_NE(first.find("100 shapes/s"), std::string::npos) << first;
    EXPECT_NE(first.find("ETA 18s"), std::string::npos) << first;
    EXPECT_EQ(first.find('\n'), std::string::npos) << "a bar must not scroll";

    for (int e = 2; e <= 10; ++e) p.update(e, 0.1, 200, 2.0);
    EXPECT_NE(out.str().find("[####################] epoch 10/10"), std::string::npos);
    EXPECT_NE(out.str().find("ETA 0s"), std::string::npos);
    EXPECT_EQ(count_lines(out.str()), 0);
    p.finish();
    EXPECT_EQ(out.str().back(), '\n');
    p.finish();  // idempotent
  }
  EXPECT_EQ(count_lines(out.str()), 1);
}

TEST(Progress, TerminalBlanksTheRestOfALongerPreviousLine) {
  std::ostringstream out;
  Progress p("s", 100, 0, "x", out, true);
  p.update(1, 0.123456, 1, 100.0);  // ETA 2h45m
  const std::size_t first = out.str().size();
  p.update(99, 1, 1, 0.0);  // shorter loss; the new line is padded to the old width
  EXPECT_EQ(out.str().size() - first, first);
}

TEST(Progress, TerminalEtaInMinutes) {
  std::ostringstream out;
  Progress p("ld", 14, 0, "codes", out, true);
  p.update(1, 1.0, 50, 5.0);  // 13 epochs left at 5 s
  EXPECT_NE(out.str().find("ETA 1m05s"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("10.0 codes/s"), std::string::npos) << out.str();
}

TEST(Progress, DestructorEndsAnOpenBarWithoutSummary) {
  std::ostringstream out;
  { Progress("s", 5, 0, "x", out, true).update(1, 1.0, 1, 1.0); }
  EXPECT_EQ(out.str().back(), '\n');
  EXPECT_EQ(out.str().find("done"), std::string::npos);
}

TEST(Progress, PlainPrintsFullLinesWithoutCarriageReturn) {
  std::ostringstream out;
  double now = 0.0;
  Progress p("stage I autoencoder", 3, 0, "shapes", out, /*terminal=*/false, 0.0,
             [&] { return now; });
  for (int e = 1; e <= 3; ++e) p.update(e, 0.25, 10, 1.0);
  p.finish();
  const std::string s = out.str();
  EXPECT_EQ(s.find('\r'), std::string::npos) << s;
  EXPECT_NE(s.find("stage I autoencoder: epoch 1/3  loss 0.25  10.0 shapes/s  ETA 2s\n"),
            std::string::npos)
      << s;
  EXPECT_NE(s.find("epoch 3/3"), std::string::npos) << s;
  EXPECT_NE(s.find("stage I autoencoder: done, 3 epochs in 3s, final loss 0.25\n"),
            std::string::npos)
      << s;
  EXPECT_EQ(count_lines(s), 4);  // interval 0: every epoch, then the summary
}

TEST(Progress, PlainRespectsTheIntervalAndAlwaysPrintsTheLastEpoch) {
  std::ostringstream out;
  double now = 100.0;
  Progress p("ld", 10, 0, "codes", out, false, 10.0, [&] { return now; });
  int printed = 0;
  auto lines_after = [&](int epoch) {
    p.update(epoch, 1.0 / epoch, 64, 3.0);
    now += 3.0;
    const int n = count_lines(out.str());
    const bool new_line = n > printed;
    printed = n;
    return new_line;
  };
  EXPECT_TRUE(lines_after(1));   // t = 100: the first line comes at once
  EXPECT_FALSE(lines_after(2));  // t = 103
  EXPECT_FALSE(lines_after(3));  // t = 106
  EXPECT_FALSE(lines_after(4));  // t = 109
  EXPECT_TRUE(lines_after(5));   // t = 112: 12 s since the last line
  EXPECT_FALSE(lines_after(6));  // t = 115
  EXPECT_FALSE(lines_after(7));  // t = 118
  EXPECT_FALSE(lines_after(8));  // t = 121 (9 s)
  EXPECT_TRUE(lines_after(9));   // t = 124
  EXPECT_TRUE(lines_after(10));  // t = 127: the last epoch, whatever the interval
  EXPECT_NE(out.str().find("epoch 10/10"), std::string::npos);
  p.finish();
  EXPECT_EQ(count_lines(out.str()), 5);  // the last epoch was shown already: only the summary
}

TEST(Progress, PlainFinishShowsASuppressedLastState) {
  std::ostringstream out;
  double now = 0.0;
  Progress p("s", 100, 40, "x", out, false, 10.0, [&] { return now; });  // resumed at epoch 40
  p.update(41, 2.0, 1, 1.0);
  p.update(42, 1.5, 1, 1.0);  // within the interval: not printed
  EXPECT_EQ(out.str().find("epoch 42/100"), std::string::npos);
  p.finish();  // stopped early: the last state and the summary
  EXPECT_NE(out.str().find("s: epoch 42/100  loss 1.5"), std::string::npos) << out.str();
  EXPECT_NE(out.str().find("s: done, 2 epochs in 2s, final loss 1.5"), std::string::npos)
      << out.str();
}

TEST(Progress, NothingToTrain) {
  std::ostringstream out;
  Progress p("s", 5, 5, "x", out, false);
  p.finish();
  EXPECT_EQ(out.str(), "s: done, 0 epochs in 0s\n");
}

}  // namespace
}  // namespace arapd::learn
